// The line protocol between the daemon's job runner and a cloudgi-worker child.
//
// stdout, one line per progress report:
//   progress <fraction> <stage> <tiles_done>/<tiles_total> <message...>\n
//     fraction: decimal in [0, 1] of the whole bake; stage: one token without whitespace
//     ("gbuffer", "direct", ...); tiles: of a tiled bake (0/0 untiled); message: the rest of
//     the line (may be empty).
// stderr, on failure, the last line:
//   error <CODE> <message...>\n
//     CODE: the absl status code name (INVALID_ARGUMENT, UNAVAILABLE, ...), so a bake error
//     keeps its code across the process boundary. Other stderr lines are free-form diagnostics.
// Exit status: 0 = the result file is written; non-zero = failed (see the error line).
//
// A serving worker (cloudgi-worker --serve) bakes one job after another: it opens and warms
// its Vulkan device first, then reads each job as two stdin lines (the job file's path, the
// result file's path) and ends each job with one stdout line: `done` (the result file is
// written) or the error line above. EOF on stdin ends it (exit 0).
#ifndef CLOUDGI_SERVER_WORKER_PROTOCOL_H_
#define CLOUDGI_SERVER_WORKER_PROTOCOL_H_

#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace cloudgi {

struct WorkerProgressLine {
  double fraction = 0;
  std::string stage;
  std::string message;
  int tiles_done = 0, tiles_total = 0;
};

std::string FormatProgressLine(double fraction, absl::string_view stage, absl::string_view message,
                               int tiles_done = 0, int tiles_total = 0);
std::optional<WorkerProgressLine> ParseProgressLine(absl::string_view line);

std::string FormatErrorLine(const absl::Status& status);
// A serving worker's end of one job: "done\n", or the error line.
std::string FormatEndOfJobLine(const absl::Status& status);
bool IsEndOfJobLine(absl::string_view line);
// The status an error line carries; nullopt when `line` is not an error line.
std::optional<absl::Status> ParseErrorLine(absl::string_view line);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_WORKER_PROTOCOL_H_
