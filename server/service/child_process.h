// Runs a child process under resource limits and watches it (design §5: bakes run out of
// process). The child gets stdin from /dev/null, its stdout is delivered line by line, the tail
// of its stderr is kept, and it is killed (SIGKILL to its process group) on request or when its
// wall-clock budget runs out.
#ifndef CLOUDGI_SERVER_SERVICE_CHILD_PROCESS_H_
#define CLOUDGI_SERVER_SERVICE_CHILD_PROCESS_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace cloudgi {

struct ChildSpec {
  std::string path;                                      // executable
  std::vector<std::string> args;                         // argv[1..]
  std::vector<std::pair<std::string, std::string>> env;  // set/override in the inherited env
  int64_t address_space_bytes = 0;                       // RLIMIT_AS; 0 = unlimited
  int64_t cpu_seconds = 0;  // RLIMIT_CPU (all threads together); 0 = unlimited
  double wall_seconds = 0;  // SIGKILL after this; 0 = never
};

struct ChildExit {
  bool exited = false;  // normal exit: exit_code is valid
  int exit_code = 0;
  int term_signal = 0;          // when !exited: the signal that ended it
  bool timed_out = false;       // we killed it: wall-clock budget
  bool kill_requested = false;  // we killed it: should_kill() said so
  std::string stderr_tail;      // last few KiB of stderr
  double wall_seconds = 0;

  // "exited with code 3", "killed by signal 11 (SIGSEGV)".
  std::string Describe() const;
  // The last non-empty stderr line.
  std::string LastStderrLine() const;
};

// Spawns `spec` and blocks until it has exited and been reaped. `on_stdout_line` gets each
// stdout line without its newline; `should_kill` is polled about every 100 ms. Fails only if
// the process could not be started.
absl::StatusOr<ChildExit> RunChild(const ChildSpec& spec,
                                   const std::function<void(absl::string_view)>& on_stdout_line,
                                   const std::function<bool()>& should_kill);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_SERVICE_CHILD_PROCESS_H_
