// bench_tiles' stage times (bench/tiles.cc): the wall time of a tiled bake's stages, from its
// progress events as they arrive.
#ifndef CLOUDGI_BENCH_STAGE_CLOCK_H_
#define CLOUDGI_BENCH_STAGE_CLOCK_H_

#include <algorithm>
#include <chrono>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace cloudgi::bench {

using Clock = std::chrono::steady_clock;

inline double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// Turns the progress events of one bake (from `start` to `end`) into stage times as they arrive:
// a list of them (~16,000 at 1 km², 0.3 MiB) would be part of the peak this bench measures.
class StageClock {
 public:
  using json = nlohmann::json;

  explicit StageClock(Clock::time_point start) : start_(start), last_at_(start) {}

  void Add(const std::string& stage, Clock::time_point at) {
    Close(at);
    if (stage == "tile") {
      in_tiles_ = true;
      if (tile_open_) tile_s_.push_back(Seconds(tile_at_, at));
      tile_open_ = true, tile_at_ = at;
    }
    first_.emplace(stage, at);
    last_stage_ = stage, last_at_ = at;
    // Until the first "tile" event these stages are the coarse cloud's, if the bake is tiled.
    last_before_tiles_ =
        !in_tiles_ && (stage == "octree" || stage == "gather" || stage == "interpolate");
  }

  void Finish(bool tiled, Clock::time_point end, json& j) {
    Close(end);
    if (tile_open_) tile_s_.push_back(Seconds(tile_at_, end));
    std::map<std::string, double> stage_s = stage_s_;  // wall seconds to the next event, per stage
    for (const auto& [stage, s] : before_tiles_s_) stage_s[tiled ? "coarse_" + stage : stage] += s;
    auto span = [&](const std::string& from, const std::string& to) -> json {
      const auto a = first_.find(from), b = first_.find(to);
      if (a == first_.end() || b == first_.end()) return nullptr;
      return Seconds(a->second, b->second);
    };
    j["stage_s"] = stage_s;
    j["before_setup_s"] =
        first_.count("setup") ? json(Seconds(start_, first_["setup"])) : json(nullptr);
    j["shadow_maps_s"] = span("plan", "shadows");
    j["coarse_cloud_s"] = span("shadows", "tile");
    j["tiles_s"] = first_.count("tile") ? json(Seconds(first_["tile"], end)) : json(nullptr);
    double sum = 0, max = 0;
    for (double s : tile_s_) sum += s, max = std::max(max, s);
    j["tile_s_max"] = tile_s_.empty() ? json(nullptr) : json(max);
    j["tile_s_mean"] =
        tile_s_.empty() ? json(nullptr) : json(sum / static_cast<double>(tile_s_.size()));
  }

 private:
  // The last event's stage runs until `at`; before the first event, "validate" does.
  void Close(Clock::time_point at) {
    const double s = Seconds(last_at_, at);
    if (last_stage_.empty()) {
      stage_s_["validate"] += s;
    } else {
      (last_before_tiles_ ? before_tiles_s_ : stage_s_)[last_stage_] += s;
    }
  }

  Clock::time_point start_, last_at_, tile_at_;
  std::string last_stage_;
  bool in_tiles_ = false, last_before_tiles_ = false, tile_open_ = false;
  std::map<std::string, double> stage_s_, before_tiles_s_;
  std::map<std::string, Clock::time_point> first_;  // each stage's first event
  std::vector<double> tile_s_;                      // per tile: its event to the next one's
};

}  // namespace cloudgi::bench

#endif  // CLOUDGI_BENCH_STAGE_CLOCK_H_
