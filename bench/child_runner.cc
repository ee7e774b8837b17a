#include "bench/child_runner.h"

#include <malloc.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>

#include "absl/strings/str_format.h"

namespace cloudgi::bench {

using nlohmann::json;

json RunChild(const std::vector<std::string>& args, json error_base) {
  std::vector<std::string> argv_s = {"/proc/self/exe"};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  auto fail = [&](const std::string& why) {
    error_base["error"] = why;
    return error_base;
  };
  int fds[2];
  if (pipe(fds) != 0) return fail("pipe() failed");
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(fds[1], STDOUT_FILENO);
    close(fds[0]);
    close(fds[1]);
    std::vector<char*> argv;
    for (std::string& a : argv_s) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  close(fds[1]);
  if (pid < 0) {
    close(fds[0]);
    return fail("fork() failed");
  }
  std::string text;
  char buf[4096];
  for (ssize_t n; (n = read(fds[0], buf, sizeof buf)) > 0;)
    text.append(buf, static_cast<size_t>(n));
  close(fds[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return fail("child printed no JSON (exit status " + std::to_string(status) + "): " + text);
  }
  return j;
}

json WithUsage(json j) {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  j["peak_rss_mib"] = static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is KiB
  j["cpu_user_s"] = usage.ru_utime.tv_sec + usage.ru_utime.tv_usec * 1e-6;
  j["cpu_sys_s"] = usage.ru_stime.tv_sec + usage.ru_stime.tv_usec * 1e-6;
  return j;
}

namespace {

// A "Vm…:" line of /proc/self/status, MiB; -1 where missing.
double StatusMib(const std::string& field) {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind(field, 0) == 0) return std::atof(line.c_str() + field.size()) / 1024.0;  // kB
  }
  return -1;
}

}  // namespace

double PeakRssMib() { return StatusMib("VmHWM:"); }

double RssMib() { return StatusMib("VmRSS:"); }

double LiveHeapMib() {
  const struct mallinfo2 m = mallinfo2();
  return static_cast<double>(m.uordblks + m.hblkhd) / (1024.0 * 1024.0);
}

std::string ResidentByKind() {
  std::ifstream smaps("/proc/self/smaps");
  std::string line;
  std::map<std::string, double> kib;  // by kind
  std::string kind = "other";
  while (std::getline(smaps, line)) {
    if (line.empty()) continue;
    if (std::isxdigit(static_cast<unsigned char>(line[0])) && line.find('-') < line.find(' ')) {
      // "lo-hi perms offset dev inode [name]": the name is the sixth field, if any.
      std::istringstream fields(line);
      std::string range, perms, offset, dev, inode, name;
      fields >> range >> perms >> offset >> dev >> inode >> name;
      kind = name.empty()                    ? "anonymous"
             : name == "[heap]"              ? "heap"
             : name.rfind("/memfd:", 0) == 0 ? "memfd"
             : name[0] == '/'                ? "files"
                                             : "other";
    } else if (line.rfind("Rss:", 0) == 0) {
      kib[kind] += std::atof(line.c_str() + 4);
    }
  }
  std::string out;
  for (const auto& [k, v] : kib)
    absl::StrAppendFormat(&out, "%s%s %.1f", out.empty() ? "" : ", ", k, v / 1024.0);
  return out + " MiB";
}

void ResetPeakRss() {
  std::ofstream clear("/proc/self/clear_refs");
  clear << "5";  // 5: reset the peak RSS to the current RSS (proc(5))
}

double ProcessCpuSeconds() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
         static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec) * 1e-6;
}

double MachineStealSeconds() {
  // The first line: "cpu  user nice system idle iowait irq softirq steal ...", in clock ticks.
  std::ifstream stat("/proc/stat");
  std::string cpu;
  long long v[8] = {};
  if (!(stat >> cpu) || cpu != "cpu") return -1;
  for (long long& x : v) {
    if (!(stat >> x)) return -1;
  }
  const long ticks = sysconf(_SC_CLK_TCK);
  return ticks > 0 ? static_cast<double>(v[7]) / static_cast<double>(ticks) : -1;
}

json MachineJson() {
  double load = -1;
  if (getloadavg(&load, 1) != 1) load = -1;
  return {{"nproc", sysconf(_SC_NPROCESSORS_ONLN)}, {"loadavg_1m_at_start", load}};
}

nlohmann::json DocumentHead(const std::string& benchmark, const std::string& baker_version,
                            const std::string& benchmark_binary, int argc, char** argv) {
  std::string command = benchmark_binary;
  for (int i = 1; i < argc; ++i) command += std::string(" ") + argv[i];
  return {{"benchmark", benchmark},
          {"baker_version", baker_version},
          {"command", command},
          {"machine", MachineJson()}};
}

}  // namespace cloudgi::bench
