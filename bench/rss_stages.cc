#include "bench/rss_stages.h"

#include <malloc.h>

#include <algorithm>
#include <cstdio>
#include <utility>

#include "absl/strings/str_cat.h"
#include "bench/child_runner.h"

namespace cloudgi::bench {

RssStages::RssStages(std::string name, std::string split, bool trace, std::set<std::string> detail)
    : name_(std::move(name)), split_(std::move(split)), trace_(trace), detail_(std::move(detail)) {}

void RssStages::Event(const std::string& stage, int tile) {
  if (trace_ || stage == split_) {
    const double peak = PeakRssMib();  // since the previous reset
    double& into = split_seen_ ? after_ : before_;
    into = std::max(into, peak);
    ResetPeakRss();
    if (trace_) {
      const std::string at = tile > 0 ? absl::StrCat(" tile ", tile) : "";
      std::fprintf(stderr, "%s: rss %s%s: %.1f MiB, peak %.1f MiB in %s\n", name_.c_str(),
                   stage.c_str(), at.c_str(), RssMib(), peak, last_.c_str());
      if (detail_.count(stage)) {
        constexpr double kMiB = 1024.0 * 1024.0;
        const struct mallinfo2 m = mallinfo2();
        std::fprintf(stderr,
                     "%s: rss at %s (tile %d): %s; heap live %.2f, free %.2f, mapped blocks "
                     "%.2f MiB\n",
                     name_.c_str(), stage.c_str(), tile, ResidentByKind().c_str(),
                     m.uordblks / kMiB, m.fordblks / kMiB, m.hblkhd / kMiB);
      }
    }
  }
  split_seen_ = split_seen_ || stage == split_;
  last_ = stage;
}

void RssStages::Finish() {
  if (split_seen_) after_ = std::max(after_, PeakRssMib());
}

}  // namespace cloudgi::bench
