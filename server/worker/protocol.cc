#include "server/worker/protocol.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace cloudgi {
namespace {

// Newlines would split a record; other control characters are harmless but unreadable.
std::string OneLine(absl::string_view s) {
  std::string out(s);
  for (char& c : out) {
    if (static_cast<unsigned char>(c) < 0x20) c = ' ';
  }
  return out;
}

// Splits off the first space-separated token.
absl::string_view Token(absl::string_view* rest) {
  const size_t sp = rest->find(' ');
  absl::string_view tok = rest->substr(0, sp);
  rest->remove_prefix(sp == absl::string_view::npos ? rest->size() : sp + 1);
  return tok;
}

}  // namespace

std::string FormatProgressLine(double fraction, absl::string_view stage, absl::string_view message,
                               int tiles_done, int tiles_total) {
  if (!(fraction >= 0)) fraction = 0;  // also catches NaN
  if (fraction > 1) fraction = 1;
  std::string tok = OneLine(stage);
  for (char& c : tok) {
    if (c == ' ') c = '_';
  }
  if (tok.empty()) tok = "bake";
  return absl::StrFormat("progress %.4f %s %d/%d %s\n", fraction, tok, std::max(0, tiles_done),
                         std::max(0, tiles_total), OneLine(message));
}

std::optional<WorkerProgressLine> ParseProgressLine(absl::string_view line) {
  if (!line.empty() && line.back() == '\n') line.remove_suffix(1);
  if (Token(&line) != "progress") return std::nullopt;
  WorkerProgressLine out;
  if (!absl::SimpleAtod(Token(&line), &out.fraction) || !(out.fraction >= 0) || out.fraction > 1) {
    return std::nullopt;
  }
  out.stage = std::string(Token(&line));
  if (out.stage.empty()) return std::nullopt;
  const absl::string_view tiles = Token(&line);
  const size_t slash = tiles.find('/');
  if (slash == absl::string_view::npos ||
      !absl::SimpleAtoi(tiles.substr(0, slash), &out.tiles_done) ||
      !absl::SimpleAtoi(tiles.substr(slash + 1), &out.tiles_total) || out.tiles_done < 0 ||
      out.tiles_total < out.tiles_done) {
    return std::nullopt;
  }
  out.message = std::string(line);
  return out;
}

std::string FormatErrorLine(const absl::Status& status) {
  return absl::StrCat("error ", absl::StatusCodeToString(status.code()), " ",
                      OneLine(status.message()), "\n");
}

std::string FormatEndOfJobLine(const absl::Status& status) {
  return status.ok() ? "done\n" : FormatErrorLine(status);
}

bool IsEndOfJobLine(absl::string_view line) {
  return line == "done" || ParseErrorLine(line).has_value();
}

std::optional<absl::Status> ParseErrorLine(absl::string_view line) {
  if (!line.empty() && line.back() == '\n') line.remove_suffix(1);
  if (Token(&line) != "error") return std::nullopt;
  const absl::string_view code_name = Token(&line);
  for (int c = 1; c <= 16; ++c) {
    const auto code = static_cast<absl::StatusCode>(c);
    if (absl::StatusCodeToString(code) == code_name) return absl::Status(code, line);
  }
  return std::nullopt;
}

}  // namespace cloudgi
