#include "server/service/child_process.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <thread>

#include "absl/strings/str_cat.h"

extern char** environ;

namespace cloudgi {
namespace {

constexpr size_t kStderrTailBytes = 8192;

// Everything the forked child needs, built before fork(): after fork() in a threaded process
// only async-signal-safe calls are allowed, so the child must not allocate.
struct ExecPlan {
  std::vector<std::string> argv_storage, env_storage;
  std::vector<char*> argv, envp;
};

ExecPlan MakePlan(const ChildSpec& spec) {
  ExecPlan p;
  p.argv_storage.push_back(spec.path);
  for (const std::string& a : spec.args) p.argv_storage.push_back(a);
  for (char** e = environ; e && *e; ++e) {
    absl::string_view kv(*e);
    bool overridden = false;
    for (const auto& [k, v] : spec.env) {
      if (kv.size() > k.size() && kv.substr(0, k.size()) == k && kv[k.size()] == '=') {
        overridden = true;
      }
    }
    if (!overridden) p.env_storage.emplace_back(kv);
  }
  for (const auto& [k, v] : spec.env) p.env_storage.push_back(absl::StrCat(k, "=", v));
  for (std::string& s : p.argv_storage) p.argv.push_back(s.data());
  p.argv.push_back(nullptr);
  for (std::string& s : p.env_storage) p.envp.push_back(s.data());
  p.envp.push_back(nullptr);
  return p;
}

[[noreturn]] void ExecChild(const ChildSpec& spec, const ExecPlan& plan, int devnull, int out_w,
                            int err_w) {
  setpgid(0, 0);  // own process group: a kill reaches anything the worker starts
  dup2(devnull, 0);
  dup2(out_w, 1);
  dup2(err_w, 2);
  close_range(3, ~0u, 0);
  if (spec.address_space_bytes > 0) {
    const rlimit as{static_cast<rlim_t>(spec.address_space_bytes),
                    static_cast<rlim_t>(spec.address_space_bytes)};
    setrlimit(RLIMIT_AS, &as);
  }
  if (spec.cpu_seconds > 0) {
    // Soft limit sends SIGXCPU; the hard limit, a little later, SIGKILL.
    const rlimit cpu{static_cast<rlim_t>(spec.cpu_seconds),
                     static_cast<rlim_t>(spec.cpu_seconds + 5)};
    setrlimit(RLIMIT_CPU, &cpu);
  }
  execve(plan.argv[0], plan.argv.data(), plan.envp.data());
  static const char kMsg[] = "error UNAVAILABLE cannot execute the bake worker\n";
  ssize_t ignored = write(2, kMsg, sizeof(kMsg) - 1);
  (void)ignored;
  _exit(127);
}

// Reads what is available on `fd`; returns false at EOF or error (the fd is then closed).
bool Drain(int& fd, std::string* buf) {
  char tmp[4096];
  const ssize_t n = read(fd, tmp, sizeof(tmp));
  if (n < 0 && (errno == EINTR || errno == EAGAIN)) return true;
  if (n <= 0) {
    close(fd);
    fd = -1;
    return false;
  }
  buf->append(tmp, static_cast<size_t>(n));
  return true;
}

}  // namespace

std::string ChildExit::Describe() const {
  if (exited) return absl::StrCat("exited with code ", exit_code);
  const char* abbrev = sigabbrev_np(term_signal);
  return absl::StrCat("killed by signal ", term_signal,
                      abbrev ? absl::StrCat(" (SIG", abbrev, ")") : std::string());
}

std::string ChildExit::LastStderrLine() const {
  absl::string_view s(stderr_tail);
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.remove_suffix(1);
  const size_t nl = s.rfind('\n');
  return std::string(nl == absl::string_view::npos ? s : s.substr(nl + 1));
}

namespace {

struct Started {
  pid_t pid;
  int out_fd, err_fd;  // read ends of the child's stdout and stderr
};

absl::StatusOr<Started> StartChild(const ChildSpec& spec, const ExecPlan& plan) {
  int out_pipe[2] = {-1, -1}, err_pipe[2] = {-1, -1};
  const int devnull = open("/dev/null", O_RDONLY | O_CLOEXEC);
  if (devnull < 0 || pipe2(out_pipe, O_CLOEXEC) != 0 || pipe2(err_pipe, O_CLOEXEC) != 0) {
    const std::string err = strerror(errno);
    for (int fd : {devnull, out_pipe[0], out_pipe[1], err_pipe[0], err_pipe[1]}) {
      if (fd >= 0) close(fd);
    }
    return absl::InternalError(absl::StrCat("bake worker: pipe: ", err));
  }
  const pid_t pid = fork();
  if (pid == 0) ExecChild(spec, plan, devnull, out_pipe[1], err_pipe[1]);
  close(devnull);
  close(out_pipe[1]);
  close(err_pipe[1]);
  if (pid < 0) {
    close(out_pipe[0]);
    close(err_pipe[0]);
    return absl::ResourceExhaustedError(absl::StrCat("bake worker: fork: ", strerror(errno)));
  }
  return Started{pid, out_pipe[0], err_pipe[0]};
}

// Reads whatever both pipes have within ~100 ms; delivers complete stdout lines.
void Pump(int fds[2], std::string* out_buf, std::string* err_buf,
          const std::function<void(absl::string_view)>& on_stdout_line) {
  pollfd pfd[2] = {{fds[0], POLLIN, 0}, {fds[1], POLLIN, 0}};
  if (poll(pfd, 2, 100) < 0 && errno != EINTR) {
    for (int i = 0; i < 2; ++i) {
      if (fds[i] >= 0) close(fds[i]);
      fds[i] = -1;
    }
    return;
  }
  if (fds[0] >= 0 && (pfd[0].revents & (POLLIN | POLLHUP | POLLERR))) Drain(fds[0], out_buf);
  if (fds[1] >= 0 && (pfd[1].revents & (POLLIN | POLLHUP | POLLERR))) Drain(fds[1], err_buf);
  for (size_t nl; (nl = out_buf->find('\n')) != std::string::npos; out_buf->erase(0, nl + 1)) {
    if (on_stdout_line) on_stdout_line(absl::string_view(*out_buf).substr(0, nl));
  }
  if (err_buf->size() > 2 * kStderrTailBytes) {
    err_buf->erase(0, err_buf->size() - kStderrTailBytes);
  }
}

}  // namespace

absl::StatusOr<ChildExit> RunChild(const ChildSpec& spec,
                                   const std::function<void(absl::string_view)>& on_stdout_line,
                                   const std::function<bool()>& should_kill) {
  const ExecPlan plan = MakePlan(spec);
  const auto start = std::chrono::steady_clock::now();
  auto seconds = [&start] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  absl::StatusOr<Started> child = StartChild(spec, plan);
  if (!child.ok()) return child.status();
  const pid_t pid = child->pid;
  ChildExit result;
  int fds[2] = {child->out_fd, child->err_fd};
  std::string out_buf, err_buf;
  bool killed = false;
  bool exited = false;
  int wstatus = 0;
  while (true) {
    // Kill decisions first, so a hung child that holds its pipes open still dies.
    if (!killed && spec.wall_seconds > 0 && seconds() > spec.wall_seconds) {
      result.timed_out = killed = true;
    } else if (!killed && should_kill && should_kill()) {
      result.kill_requested = killed = true;
    }
    if (killed) {
      kill(-pid, SIGKILL);  // its process group, then itself (in case setpgid had not run yet)
      kill(pid, SIGKILL);
    }
    // Once the worker has exited (seen without reaping it, so its pid and process group id
    // cannot be reused yet), anything it started dies too: a leftover grandchild must neither
    // outlive the job nor hold the pipes open and stall the job until it exits by itself.
    if (!exited) {
      siginfo_t info{};
      if (waitid(P_PID, pid, &info, WEXITED | WNOHANG | WNOWAIT) == 0 && info.si_pid == pid) {
        exited = true;
        kill(-pid, SIGKILL);
      }
    }
    if (fds[0] >= 0 || fds[1] >= 0) {
      Pump(fds, &out_buf, &err_buf, on_stdout_line);
      continue;
    }
    if (waitpid(pid, &wstatus, WNOHANG) == pid) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (err_buf.size() > kStderrTailBytes) err_buf.erase(0, err_buf.size() - kStderrTailBytes);
  result.stderr_tail = std::move(err_buf);
  result.exited = WIFEXITED(wstatus);
  result.exit_code = result.exited ? WEXITSTATUS(wstatus) : 0;
  result.term_signal = WIFSIGNALED(wstatus) ? WTERMSIG(wstatus) : 0;
  result.wall_seconds = seconds();
  return result;
}

}  // namespace cloudgi
