#include "bench/tiles_summary.h"

#include <algorithm>
#include <limits>

namespace cloudgi::bench {

using json = nlohmann::json;

json TilesSummary(const json& cases) {
  const json* lo = nullptr;
  const json* hi = nullptr;
  bool under_budget = true;
  int ok = 0;
  // How far the plan's estimate lies above the measured peak, at the closest case (< 1: the
  // plan under-estimated, and a budget between the two would be exceeded).
  double estimate_over_peak = std::numeric_limits<double>::infinity();
  for (const json& c : cases) {
    if (c.contains("error") || !c.contains("wall_s")) {
      under_budget = false;  // unknown for a failed case: not shown to be under
      continue;
    }
    ++ok;
    if (!(c["peak_rss_mib"].get<double>() <= c["memory_budget_mib"].get<double>()))
      under_budget = false;
    estimate_over_peak = std::min(estimate_over_peak, c["estimated_peak_mib"].get<double>() /
                                                          c["peak_rss_mib"].get<double>());
    if (!lo || c["area_m2"].get<double>() < (*lo)["area_m2"].get<double>()) lo = &c;
    if (!hi || c["area_m2"].get<double>() > (*hi)["area_m2"].get<double>()) hi = &c;
  }
  json s{{"cases_used", ok},
         {"rss_under_budget", ok > 0 && under_budget},
         {"least_estimate_over_peak", ok > 0 ? json(estimate_over_peak) : json(nullptr)}};
  if (ok >= 2 && lo != hi) {
    const double lo_cost = (*lo)["per_texel_us"].get<double>();
    const double lo_cpu = (*lo)["per_texel_cpu_us"].get<double>();
    const double rss_growth =
        (*hi)["peak_rss_mib"].get<double>() - (*lo)["peak_rss_mib"].get<double>();
    const double coarse_growth =
        (*hi)["coarse_cloud_mib"].get<double>() - (*lo)["coarse_cloud_mib"].get<double>();
    s["smallest_side_m"] = (*lo)["side_m"];
    s["largest_side_m"] = (*hi)["side_m"];
    s["area_ratio"] = (*hi)["area_m2"].get<double>() / (*lo)["area_m2"].get<double>();
    s["texel_ratio"] = (*lo)["texels"].get<double>() > 0
                           ? json((*hi)["texels"].get<double>() / (*lo)["texels"].get<double>())
                           : json(nullptr);
    s["per_texel_cost_ratio_largest_over_smallest"] =
        lo_cost > 0 ? json((*hi)["per_texel_us"].get<double>() / lo_cost) : json(nullptr);
    s["per_texel_cpu_ratio_largest_over_smallest"] =
        lo_cpu > 0 ? json((*hi)["per_texel_cpu_us"].get<double>() / lo_cpu) : json(nullptr);
    s["rss_growth_mib"] = rss_growth;
    s["coarse_cloud_growth_mib"] = coarse_growth;
    // Where the growth is: the input's own live heap, and the live heap between tiles (input
    // included). Null when a case was not tiled.
    const auto growth = [&](const char* key) {
      return (*hi)[key].is_number() && (*lo)[key].is_number()
                 ? json((*hi)[key].get<double>() - (*lo)[key].get<double>())
                 : json(nullptr);
    };
    s["input_heap_growth_mib"] = growth("input_heap_mib");
    s["tile_start_heap_growth_mib"] = growth("tile_start_heap_mib");
    // rss_growth split in two when the tiles set the peak: what the tiles start on, and what
    // the largest tile adds to that.
    s["tile_start_rss_growth_mib"] = growth("tile_start_rss_mib");
    s["tile_excess_growth_mib"] = growth("tile_excess_mib");
    // Each stage's highest peak within a tile, largest world less smallest (stages both have):
    // whether one stage or all of them grow.
    json stages = json::object();
    if ((*hi)["tile_stage_peaks_mib"].is_object() && (*lo)["tile_stage_peaks_mib"].is_object()) {
      for (const auto& [stage, peak] : (*hi)["tile_stage_peaks_mib"].items()) {
        if ((*lo)["tile_stage_peaks_mib"].contains(stage)) {
          stages[stage] = peak.get<double>() - (*lo)["tile_stage_peaks_mib"][stage].get<double>();
        }
      }
    }
    s["tile_stage_peak_growth_mib"] = stages;
    s["largest_coarse_cloud_mib"] = (*hi)["coarse_cloud_mib"];
    // Issue 5: the peak RSS may grow with the world by no more than the coarse cloud, the one
    // whole-world structure of a tiled bake.
    s["rss_growth_within_coarse_cloud"] = rss_growth <= (*hi)["coarse_cloud_mib"].get<double>();
    s["per_texel_cost_within_aim"] =
        lo_cost > 0 && (*hi)["per_texel_us"].get<double>() / lo_cost <= kTargetPerTexelCostRatio;
    // The same aim in CPU time, which leaves out what the hypervisor took ("steal_share").
    s["per_texel_cpu_within_aim"] =
        lo_cpu > 0 && (*hi)["per_texel_cpu_us"].get<double>() / lo_cpu <= kTargetPerTexelCostRatio;
  } else {
    for (const char* key :
         {"per_texel_cost_ratio_largest_over_smallest", "per_texel_cpu_ratio_largest_over_smallest",
          "rss_growth_mib", "coarse_cloud_growth_mib", "input_heap_growth_mib",
          "tile_start_heap_growth_mib", "tile_start_rss_growth_mib", "tile_excess_growth_mib",
          "tile_stage_peak_growth_mib"})
      s[key] = nullptr;
  }
  // rss_growth_max_mib: the largest world's coarse cloud (null without two worlds).
  s["aims"] = {{"per_texel_cost_ratio_max", kTargetPerTexelCostRatio},
               {"rss_under_budget", true},
               {"rss_growth_max_mib", ok >= 2 && lo != hi ? (*hi)["coarse_cloud_mib"] : json()}};
  return s;
}

}  // namespace cloudgi::bench
