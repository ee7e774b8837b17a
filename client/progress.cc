#include "client/progress.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace cloudgi {
namespace {

int Percent(double fraction) {
  if (!(fraction > 0)) return 0;  // also NaN
  return static_cast<int>(std::floor(std::min(fraction, 1.0) * 100.0 + 1e-9));
}

std::string StageText(const ProgressUpdate& p) {
  return p.message.empty() ? p.stage : absl::StrCat(p.stage, ": ", p.message);
}

}  // namespace

std::string FormatProgressLine(const ProgressUpdate& p) {
  return absl::StrFormat("[%3d%%] %s", Percent(p.fraction), StageText(p));
}

std::string FormatProgressBar(const ProgressUpdate& p, int columns) {
  constexpr int kBarWidth = 20;
  const int pct = Percent(p.fraction);
  const int filled = pct * kBarWidth / 100;
  std::string line =
      absl::StrCat("[", std::string(filled, '#'), std::string(kBarWidth - filled, '-'),
                   absl::StrFormat("] %3d%% ", pct), StageText(p));
  if (p.tiles_total > 0) absl::StrAppend(&line, "  tiles ", p.tiles_done, "/", p.tiles_total);
  if (p.eta_seconds >= 0) {
    absl::StrAppend(&line, absl::StrFormat("  ETA %.0fs", p.eta_seconds));
  }
  if (columns > 1 && static_cast<int>(line.size()) > columns - 1) line.resize(columns - 1);
  return line;
}

ProgressPrinter::ProgressPrinter(std::FILE* out, bool tty, int columns)
    : out_(out), tty_(tty), columns_(columns) {}

void ProgressPrinter::Update(const ProgressUpdate& p) {
  const std::string text = tty_ ? FormatProgressBar(p, columns_) : FormatProgressLine(p);
  if (text == last_) return;
  if (tty_) {
    // Pad over the previous, possibly longer, line instead of relying on terminal escapes.
    const size_t pad = last_.size() > text.size() ? last_.size() - text.size() : 0;
    std::fprintf(out_, "\r%s%s", text.c_str(), std::string(pad, ' ').c_str());
    bar_open_ = true;
  } else {
    std::fprintf(out_, "%s\n", text.c_str());
  }
  std::fflush(out_);
  last_ = text;
}

void ProgressPrinter::Finish() {
  if (bar_open_) std::fprintf(out_, "\n");
  bar_open_ = false;
  last_.clear();
  std::fflush(out_);
}

}  // namespace cloudgi
