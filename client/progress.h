// Bake progress for people: a bar redrawn in place on a terminal, plain lines otherwise (logs,
// CI), e.g. "[ 42%] direct: Floor".
#ifndef CLOUDGI_CLIENT_PROGRESS_H_
#define CLOUDGI_CLIENT_PROGRESS_H_

#include <cstdio>
#include <string>

namespace cloudgi {

struct ProgressUpdate {
  double fraction = 0;                  // 0..1 of the whole bake (clamped)
  std::string stage;                    // "queued", "gbuffer", "direct", ...
  std::string message;                  // e.g. the model being baked; may be empty
  double eta_seconds = -1;              // < 0 = unknown
  int tiles_done = 0, tiles_total = 0;  // a tiled bake's tiles (0 / 0 untiled)
};

// "[ 42%] direct: Floor" (no message: "[ 42%] direct"). Percent rounds down so 100% means done.
std::string FormatProgressLine(const ProgressUpdate& p);
// A fixed-width bar line for terminals, without the leading '\r':
// "[##########----------]  50% direct: Floor  tiles 3/16  ETA 12s", cut to `columns` characters.
std::string FormatProgressBar(const ProgressUpdate& p, int columns);

class ProgressPrinter {
 public:
  // `tty` selects the redrawn bar (pass isatty(fileno(out))).
  ProgressPrinter(std::FILE* out, bool tty, int columns = 80);
  void Update(const ProgressUpdate& p);
  // Ends the bar line on a terminal, so the next output starts on a fresh line.
  void Finish();

 private:
  std::FILE* out_;
  bool tty_;
  int columns_;
  std::string last_;  // last text printed, to skip repeats
  bool bar_open_ = false;
};

}  // namespace cloudgi

#endif  // CLOUDGI_CLIENT_PROGRESS_H_
