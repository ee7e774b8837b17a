// Runs a child process under resource limits and watches it (design §5: bakes run out of
// process). The child gets stdin from /dev/null (or a pipe the parent writes: a standby worker
// told its job later), its stdout is delivered line by line, the tail of its stderr is kept, and
// it is killed (SIGKILL to its process group) on request or when its wall-clock budget runs out.
#ifndef CLOUDGI_SERVER_SERVICE_CHILD_PROCESS_H_
#define CLOUDGI_SERVER_SERVICE_CHILD_PROCESS_H_

#include <cstdint>
#include <functional>
#include <memory>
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
  bool stdin_pipe = false;  // stdin: a pipe for SpawnedChild::Send, not /dev/null
};

struct ChildExit {
  bool exited = false;  // normal exit: exit_code is valid
  int exit_code = 0;
  int term_signal = 0;          // when !exited: the signal that ended it
  bool timed_out = false;       // we killed it: wall-clock budget
  bool kill_requested = false;  // we killed it: should_kill() said so
  std::string stderr_tail;      // last few KiB of stderr
  double wall_seconds = 0;
  // WatchChild's `end_of_job` saw this stdout line: the child finished a job and lives on
  // (exited, exit_code and term_signal say nothing then).
  bool job_ended = false;
  std::string end_line;

  // "exited with code 3", "killed by signal 11 (SIGSEGV)".
  std::string Describe() const;
  // The last non-empty stderr line.
  std::string LastStderrLine() const;
};

// A started child that nobody watches yet (a standby worker). Destroying it kills its process
// group and reaps it.
class SpawnedChild {
 public:
  ~SpawnedChild();
  SpawnedChild(const SpawnedChild&) = delete;
  SpawnedChild& operator=(const SpawnedChild&) = delete;
  // Writes `text` to its stdin (ChildSpec::stdin_pipe); UNAVAILABLE when it is gone.
  absl::Status Send(absl::string_view text);
  // True until it exits.
  bool Running() const;
  // CPU seconds it has used so far (user + system, all threads; /proc), -1 when unknown.
  double CpuSeconds() const;

 private:
  friend absl::StatusOr<std::unique_ptr<SpawnedChild>> SpawnChild(const ChildSpec& spec);
  friend ChildExit WatchChild(SpawnedChild& child, double wall_seconds,
                              const std::function<void(absl::string_view)>& on_stdout_line,
                              const std::function<bool()>& should_kill,
                              const std::function<bool(absl::string_view)>& end_of_job);
  SpawnedChild() = default;
  int pid_ = -1;
  int out_fd_ = -1, err_fd_ = -1, in_fd_ = -1;
  bool reaped_ = false;
};

// Starts `spec`'s process (its limits apply from now; its wall clock is WatchChild's).
absl::StatusOr<std::unique_ptr<SpawnedChild>> SpawnChild(const ChildSpec& spec);

// Watches `child` until it has exited and been reaped, or (`end_of_job`, may be null) until it
// prints a stdout line that ends its job (ChildExit::job_ended; it keeps running).
// `on_stdout_line` gets every other stdout line without its newline; `should_kill` is polled
// about every 100 ms; SIGKILL after `wall_seconds` from now (0 = never).
ChildExit WatchChild(SpawnedChild& child, double wall_seconds,
                     const std::function<void(absl::string_view)>& on_stdout_line,
                     const std::function<bool()>& should_kill,
                     const std::function<bool(absl::string_view)>& end_of_job = nullptr);

// Spawns `spec` and blocks until it has exited and been reaped. `on_stdout_line` gets each
// stdout line without its newline; `should_kill` is polled about every 100 ms. Fails only if
// the process could not be started.
absl::StatusOr<ChildExit> RunChild(const ChildSpec& spec,
                                   const std::function<void(absl::string_view)>& on_stdout_line,
                                   const std::function<bool()>& should_kill);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_SERVICE_CHILD_PROCESS_H_
