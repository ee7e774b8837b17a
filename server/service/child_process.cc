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
#include <cstdio>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"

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

[[noreturn]] void ExecChild(const ChildSpec& spec, const ExecPlan& plan, int in_r, int out_w,
                            int err_w) {
  setpgid(0, 0);  // own process group: a kill reaches anything the worker starts
  dup2(in_r, 0);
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

namespace {}  // namespace

absl::StatusOr<std::unique_ptr<SpawnedChild>> SpawnChild(const ChildSpec& spec) {
  const ExecPlan plan = MakePlan(spec);
  int out_pipe[2] = {-1, -1}, err_pipe[2] = {-1, -1}, in_pipe[2] = {-1, -1};
  const auto close_all = [&] {
    for (int fd : {in_pipe[0], in_pipe[1], out_pipe[0], out_pipe[1], err_pipe[0], err_pipe[1]}) {
      if (fd >= 0) close(fd);
    }
  };
  const bool opened =
      (spec.stdin_pipe ? pipe2(in_pipe, O_CLOEXEC) == 0
                       : (in_pipe[0] = open("/dev/null", O_RDONLY | O_CLOEXEC)) >= 0) &&
      pipe2(out_pipe, O_CLOEXEC) == 0 && pipe2(err_pipe, O_CLOEXEC) == 0;
  if (!opened) {
    const std::string err = strerror(errno);
    close_all();
    return absl::InternalError(absl::StrCat("bake worker: pipe: ", err));
  }
  const pid_t pid = fork();
  if (pid == 0) ExecChild(spec, plan, in_pipe[0], out_pipe[1], err_pipe[1]);
  for (int* fd : {&in_pipe[0], &out_pipe[1], &err_pipe[1]}) close(std::exchange(*fd, -1));
  if (pid < 0) {
    const std::string err = strerror(errno);
    close_all();
    return absl::ResourceExhaustedError(absl::StrCat("bake worker: fork: ", err));
  }
  std::unique_ptr<SpawnedChild> child(new SpawnedChild());
  child->pid_ = pid;
  child->in_fd_ = in_pipe[1];
  child->out_fd_ = out_pipe[0];
  child->err_fd_ = err_pipe[0];
  return child;
}

SpawnedChild::~SpawnedChild() {
  if (!reaped_ && pid_ > 0) {
    kill(-pid_, SIGKILL);
    kill(pid_, SIGKILL);
    int wstatus = 0;
    while (waitpid(pid_, &wstatus, 0) < 0 && errno == EINTR) {
    }
  }
  for (int fd : {in_fd_, out_fd_, err_fd_}) {
    if (fd >= 0) close(fd);
  }
}

bool SpawnedChild::Running() const {
  siginfo_t info{};
  return !reaped_ && waitid(P_PID, pid_, &info, WEXITED | WNOHANG | WNOWAIT) == 0 &&
         info.si_pid != pid_;
}

double SpawnedChild::CpuSeconds() const {
  // /proc/<pid>/stat: "pid (comm) state ..." with utime and stime the 14th and 15th fields;
  // comm may hold spaces, so count from the last ')'.
  const int fd = open(absl::StrCat("/proc/", pid_, "/stat").c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return -1;
  char buf[1024];
  const ssize_t n = read(fd, buf, sizeof(buf) - 1);
  close(fd);
  if (n <= 0) return -1;
  buf[n] = '\0';
  const char* p = strrchr(buf, ')');
  if (!p) return -1;
  unsigned long long utime = 0, stime = 0;
  // After ')': state (field 3) ... utime is field 14, stime 15.
  if (sscanf(p + 1, " %*c %*d %*d %*d %*d %*d %*u %*u %*u %*u %*u %llu %llu", &utime, &stime) !=
      2) {
    return -1;
  }
  return static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

absl::Status SpawnedChild::Send(absl::string_view text) {
  if (in_fd_ < 0) return absl::UnavailableError("bake worker: no stdin pipe");
  // A child that died meanwhile must not kill the daemon with SIGPIPE: block it on this thread
  // for the write, and take back a SIGPIPE that write raised.
  sigset_t pipe_set, old;
  sigemptyset(&pipe_set);
  sigaddset(&pipe_set, SIGPIPE);
  pthread_sigmask(SIG_BLOCK, &pipe_set, &old);
  bool ok = true;
  while (!text.empty()) {
    const ssize_t n = write(in_fd_, text.data(), text.size());
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      ok = false;
      break;
    }
    text.remove_prefix(static_cast<size_t>(n));
  }
  const int saved = errno;
  if (!ok && saved == EPIPE) {
    const timespec none{0, 0};
    sigtimedwait(&pipe_set, nullptr, &none);
  }
  pthread_sigmask(SIG_SETMASK, &old, nullptr);
  if (!ok) return absl::UnavailableError(absl::StrCat("bake worker stdin: ", strerror(saved)));
  return absl::OkStatus();
}

namespace {

// Reads whatever both pipes have within ~100 ms; delivers complete stdout lines. Returns true,
// with the line in `*end_line`, once a line satisfies `is_end` (it is not delivered).
bool Pump(int* out_fd, int* err_fd, std::string* out_buf, std::string* err_buf,
          const std::function<void(absl::string_view)>& on_stdout_line,
          const std::function<bool(absl::string_view)>& is_end, std::string* end_line) {
  pollfd pfd[2] = {{*out_fd, POLLIN, 0}, {*err_fd, POLLIN, 0}};
  if (poll(pfd, 2, 100) < 0 && errno != EINTR) {
    for (int* fd : {out_fd, err_fd}) {
      if (*fd >= 0) close(std::exchange(*fd, -1));
    }
    return false;
  }
  if (*out_fd >= 0 && (pfd[0].revents & (POLLIN | POLLHUP | POLLERR))) Drain(*out_fd, out_buf);
  if (*err_fd >= 0 && (pfd[1].revents & (POLLIN | POLLHUP | POLLERR))) Drain(*err_fd, err_buf);
  for (size_t nl; (nl = out_buf->find('\n')) != std::string::npos; out_buf->erase(0, nl + 1)) {
    const absl::string_view line = absl::string_view(*out_buf).substr(0, nl);
    if (is_end && is_end(line)) {
      *end_line = std::string(line);
      out_buf->erase(0, nl + 1);
      return true;
    }
    if (on_stdout_line) on_stdout_line(line);
  }
  if (err_buf->size() > 2 * kStderrTailBytes) {
    err_buf->erase(0, err_buf->size() - kStderrTailBytes);
  }
  return false;
}

}  // namespace

absl::StatusOr<ChildExit> RunChild(const ChildSpec& spec,
                                   const std::function<void(absl::string_view)>& on_stdout_line,
                                   const std::function<bool()>& should_kill) {
  ASSIGN_OR_RETURN(std::unique_ptr<SpawnedChild> child, SpawnChild(spec));
  return WatchChild(*child, spec.wall_seconds, on_stdout_line, should_kill);
}

ChildExit WatchChild(SpawnedChild& child, double wall_seconds,
                     const std::function<void(absl::string_view)>& on_stdout_line,
                     const std::function<bool()>& should_kill,
                     const std::function<bool(absl::string_view)>& end_of_job) {
  const auto start = std::chrono::steady_clock::now();
  auto seconds = [&start] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  const pid_t pid = child.pid_;
  ChildExit result;
  std::string out_buf, err_buf;
  bool killed = false;
  bool exited = false;
  int wstatus = 0;
  while (true) {
    // Kill decisions first, so a hung child that holds its pipes open still dies.
    if (!killed && wall_seconds > 0 && seconds() > wall_seconds) {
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
    if (child.out_fd_ >= 0 || child.err_fd_ >= 0) {
      if (Pump(&child.out_fd_, &child.err_fd_, &out_buf, &err_buf, on_stdout_line,
               killed ? nullptr : end_of_job, &result.end_line)) {
        result.job_ended = true;  // it lives on, for the next job
        break;
      }
      continue;
    }
    if (waitpid(pid, &wstatus, WNOHANG) == pid) {
      child.reaped_ = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (err_buf.size() > kStderrTailBytes) err_buf.erase(0, err_buf.size() - kStderrTailBytes);
  result.stderr_tail = std::move(err_buf);
  result.wall_seconds = seconds();
  if (result.job_ended) return result;
  result.exited = WIFEXITED(wstatus);
  result.exit_code = result.exited ? WEXITSTATUS(wstatus) : 0;
  result.term_signal = WIFSIGNALED(wstatus) ? WTERMSIG(wstatus) : 0;
  return result;
}

}  // namespace cloudgi
