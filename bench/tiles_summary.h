// bench_tiles' summary (bench/tiles.cc): the aims over the cases that baked, from the
// smallest and the largest world by area (docs/benchmarks.md lists its fields).
#ifndef CLOUDGI_BENCH_TILES_SUMMARY_H_
#define CLOUDGI_BENCH_TILES_SUMMARY_H_

#include <nlohmann/json.hpp>

namespace cloudgi::bench {

// The largest world's per-texel cost over the smallest's may be at most this (issue 5).
inline constexpr double kTargetPerTexelCostRatio = 1.3;

// `cases`: the children's JSON documents; a case with "error" (or no "wall_s") did not bake.
nlohmann::json TilesSummary(const nlohmann::json& cases);

}  // namespace cloudgi::bench

#endif  // CLOUDGI_BENCH_TILES_SUMMARY_H_
