#include "bench/rss_stages.h"

#include <malloc.h>

#include <algorithm>
#include <cstdio>
#include <utility>

#include "absl/strings/str_cat.h"
#include "bench/child_runner.h"

namespace cloudgi::bench {

RssStages::RssStages(std::string name, std::string split, std::string tile, bool trace,
                     std::set<std::string> detail)
    : name_(std::move(name)),
      split_(std::move(split)),
      tile_(std::move(tile)),
      trace_(trace),
      detail_(std::move(detail)) {}

void RssStages::Event(const std::string& stage, int tile) {
  const bool tile_begins = !split_seen_ && stage == tile_;
  // Within a tile the peak is read at every event, so that each stage's share shows.
  if (trace_ || in_tile_ || stage == split_ || tile_begins) {
    const double peak = PeakRssMib();  // since the previous reset
    double& into = split_seen_ ? after_ : before_;
    into = std::max(into, peak);
    if (in_tile_) TilePeak(peak);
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
  if (stage == split_) in_tile_ = false;
  if (tile_begins) {
    tile_starts_.push_back(RssMib());
    tile_heaps_.push_back(LiveHeapMib());
    tile_peaks_.push_back(tile_starts_.back());
    tile_peak_stages_.push_back(stage);
    in_tile_ = true;
  }
  split_seen_ = split_seen_ || stage == split_;
  last_ = stage;
}

void RssStages::TilePeak(double peak) {
  double& stage_peak = stage_peaks_[last_];
  stage_peak = std::max(stage_peak, peak);
  if (peak > tile_peaks_.back()) {
    tile_peaks_.back() = peak;
    tile_peak_stages_.back() = last_;
  }
}

void RssStages::Finish() {
  const double peak = PeakRssMib();
  if (split_seen_) after_ = std::max(after_, peak);
  if (in_tile_) TilePeak(peak);
}

void RssStages::TileFigures(nlohmann::json* j) const {
  using nlohmann::json;
  const auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  if (tile_starts_.empty()) {
    for (const char* key :
         {"tile_start_rss_mib", "tile_start_heap_mib", "tile_peak_rss_mib", "tile_excess_mib",
          "tile_peak_stage", "tile_stage_peaks_mib", "tile_peak_stage_counts"})
      (*j)[key] = nullptr;
    return;
  }
  const double start = median(tile_starts_);
  const size_t largest = static_cast<size_t>(
      std::max_element(tile_peaks_.begin(), tile_peaks_.end()) - tile_peaks_.begin());
  (*j)["tile_start_rss_mib"] = start;
  (*j)["tile_start_heap_mib"] = median(tile_heaps_);
  (*j)["tile_peak_rss_mib"] = tile_peaks_[largest];
  (*j)["tile_excess_mib"] = tile_peaks_[largest] - start;
  (*j)["tile_peak_stage"] = tile_peak_stages_[largest];
  json stages = json::object(), counts = json::object();
  for (const auto& [stage, peak] : stage_peaks_) stages[stage] = peak;
  for (const std::string& stage : tile_peak_stages_) {
    counts[stage] = counts.value(stage, 0) + 1;
  }
  (*j)["tile_stage_peaks_mib"] = stages;
  (*j)["tile_peak_stage_counts"] = counts;
}

}  // namespace cloudgi::bench
