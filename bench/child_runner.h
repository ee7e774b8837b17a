// What every benchmark binary here shares: each case runs in a child process (the binary
// re-executed with --child) so its peak RSS is its own and no case warms caches for the next.
#ifndef CLOUDGI_BENCH_CHILD_RUNNER_H_
#define CLOUDGI_BENCH_CHILD_RUNNER_H_

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace cloudgi::bench {

// Runs /proc/self/exe with `args` (argv[1..]) and returns the JSON object it printed on stdout;
// otherwise `error_base` plus an "error" naming what went wrong.
nlohmann::json RunChild(const std::vector<std::string>& args, nlohmann::json error_base);

// `j` plus this process's peak_rss_mib (getrusage ru_maxrss: the whole process, incl. the
// in-process Vulkan driver), cpu_user_s and cpu_sys_s.
nlohmann::json WithUsage(nlohmann::json j);

// This process's peak resident memory (VmHWM, MiB) since it started or since the last
// ResetPeakRss; -1 where unknown.
double PeakRssMib();
// This process's resident memory now (VmRSS, MiB); -1 where unknown.
double RssMib();
// This process's resident memory by kind of mapping (/proc/self/smaps): "anonymous 60.1, files
// 54.0, heap 25.0, … MiB" (files: mapped files, the driver's libraries among them).
std::string ResidentByKind();
// Bytes in live heap blocks (glibc's mallinfo2: arena and mmapped blocks in use, every thread's
// arena), the caller's and the Vulkan driver's included. Unlike the peak RSS it does not depend
// on which freed pages glibc still holds, so it moves by the bytes a change keeps or frees.
double LiveHeapMib();
// Starts the peak over from the memory resident now (/proc/self/clear_refs), so that a later
// PeakRssMib is one stage's own. ru_maxrss may then under-report the whole run's peak: a caller
// keeps the PeakRssMib it read before and reports the larger.
void ResetPeakRss();

// CPU seconds (user + system, every thread: the in-process Vulkan driver's too) this process
// has used so far.
double ProcessCpuSeconds();

// CPU seconds the hypervisor has taken from this machine so far, summed over its CPUs (the
// "steal" column of /proc/stat); -1 where unknown. On a shared virtual machine a case's wall
// time includes whatever share of it was stolen; its CPU time does not.
double MachineStealSeconds();

// nproc and the 1-minute load average now (other work on the machine skews wall times).
nlohmann::json MachineJson();

// The head of a benchmark's document: benchmark, baker_version, command (argv joined, the
// binary named `benchmark_binary`) and machine.
nlohmann::json DocumentHead(const std::string& benchmark, const std::string& baker_version,
                            const std::string& benchmark_binary, int argc, char** argv);

}  // namespace cloudgi::bench

#endif  // CLOUDGI_BENCH_CHILD_RUNNER_H_
