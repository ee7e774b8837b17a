// Runs bench_tiles --quick and checks the JSON document's shape and the plan it reports (never
// its timings).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>
#include <utility>

#include "bench/run_json.h"

namespace {

TEST(BenchTiles, QuickRunPrintsOneJsonDocument) {
  int status = -1;
  const nlohmann::json doc = cloudgi::bench::RunJson(BENCH_BINARY, "--quick", &status);
  ASSERT_TRUE(doc.is_object()) << doc.dump();
  ASSERT_FALSE(doc.contains("unparsed")) << doc.dump();
  ASSERT_EQ(status, 0) << doc.dump();
  EXPECT_EQ(doc["benchmark"], "tiles");
  EXPECT_GE(doc["machine"]["nproc"].get<int>(), 1);
  EXPECT_FALSE(doc["machine"]["vulkan_device"].get<std::string>().empty());
  EXPECT_TRUE(doc["settings"]["quick"].get<bool>());
  EXPECT_GT(doc["settings"]["tile_size"].get<double>(), 0.0);
  ASSERT_EQ(doc["cases"].size(), 1u);
  const nlohmann::json& c = doc["cases"][0];
  ASSERT_FALSE(c.contains("error")) << c.dump();
  EXPECT_GT(c["side_m"].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(c["area_m2"].get<double>(),
                   c["side_m"].get<double>() * c["side_m"].get<double>());
  EXPECT_GT(c["models"].get<int>(), 0);
  EXPECT_GE(c["lights"].get<int>(), 1);  // the sun at least
  EXPECT_GT(c["texels"].get<int64_t>(), 0);
  EXPECT_TRUE(c["tiled"].get<bool>());
  EXPECT_GE(c["tiles"].get<int>(), 2);
  EXPECT_EQ(c["tile_size"].get<double>(), doc["settings"]["tile_size"].get<double>());
  EXPECT_GT(c["tile_margin"].get<double>(), 0.0);  // the baker's default, resolved
  EXPECT_GT(c["wall_s"].get<double>(), 0.0);
  EXPECT_GT(c["texels_per_s"].get<double>(), 0.0);
  EXPECT_GT(c["per_texel_us"].get<double>(), 0.0);
  // The bake's CPU time (every thread): at least some, and at most all cores for its wall time.
  EXPECT_GT(c["bake_cpu_s"].get<double>(), 0.0);
  EXPECT_LE(c["bake_cpu_s"].get<double>(),
            1.05 * c["wall_s"].get<double>() * doc["machine"]["nproc"].get<double>() + 0.05);
  EXPECT_GT(c["per_texel_cpu_us"].get<double>(), 0.0);
  if (!c["steal_share"].is_null()) {
    EXPECT_GE(c["steal_share"].get<double>(), 0.0);
    EXPECT_LE(c["steal_share"].get<double>(), 1.0);
  }
  EXPECT_GT(c["peak_rss_mib"].get<double>(), 1.0);
  // The plan's estimate lies above what the bake held (server/bake/memory_plan.h): a plan that
  // fits its budget stays under it.
  EXPECT_GT(c["estimated_peak_mib"].get<double>(), c["peak_rss_mib"].get<double>())
      << c["estimate"].get<std::string>();
  // Each tile's own peak is at least its start, and the largest is within the whole run's peak.
  EXPECT_GT(c["tile_start_rss_mib"].get<double>(), 1.0);
  EXPECT_GE(c["tile_peak_rss_mib"].get<double>(), c["tile_start_rss_mib"].get<double>());
  EXPECT_LE(c["tile_peak_rss_mib"].get<double>(), c["peak_rss_mib"].get<double>());
  EXPECT_DOUBLE_EQ(c["tile_excess_mib"].get<double>(),
                   c["tile_peak_rss_mib"].get<double>() - c["tile_start_rss_mib"].get<double>());
  // Every stage's highest peak is within the largest tile's, which is its stage's; each tile
  // peaked in one stage.
  const std::string stage = c["tile_peak_stage"].get<std::string>();
  ASSERT_TRUE(c["tile_stage_peaks_mib"].contains(stage)) << stage;
  EXPECT_DOUBLE_EQ(c["tile_stage_peaks_mib"][stage].get<double>(),
                   c["tile_peak_rss_mib"].get<double>());
  for (const auto& [name, peak] : c["tile_stage_peaks_mib"].items()) {
    EXPECT_LE(peak.get<double>(), c["tile_peak_rss_mib"].get<double>()) << name;
  }
  int64_t peaked = 0;
  for (const auto& [name, count] : c["tile_peak_stage_counts"].items()) {
    EXPECT_GT(count.get<int64_t>(), 0) << name;
    peaked += count.get<int64_t>();
  }
  EXPECT_EQ(peaked, c["tiles"].get<int64_t>());
  EXPECT_GT(c["tile_start_heap_mib"].get<double>(), 0.0);
  EXPECT_GT(c["memory_budget_mib"].get<double>(), 0.0);
  EXPECT_GT(c["estimated_peak_mib"].get<double>(), 0.0);
  EXPECT_FALSE(c["estimate"].get<std::string>().empty());
  EXPECT_GT(c["coarse_surfels"].get<int64_t>(), 0);
  EXPECT_GT(c["coarse_cloud_bytes"].get<int64_t>(), 0);
  EXPECT_GT(c["coarse_bytes_per_m2"].get<double>(), 0.0);
  EXPECT_TRUE(c["warnings"].is_number_integer());
  EXPECT_TRUE(c["stage_s"].is_object());
  EXPECT_TRUE(c["coarse_cloud_s"].is_number());
  EXPECT_TRUE(c["tile_s_max"].is_number());
  const nlohmann::json& s = doc["summary"];
  EXPECT_EQ(s["cases_used"].get<int>(), 1);
  EXPECT_TRUE(s["rss_under_budget"].is_boolean());
  EXPECT_DOUBLE_EQ(s["least_estimate_over_peak"].get<double>(),
                   c["estimated_peak_mib"].get<double>() / c["peak_rss_mib"].get<double>());
  EXPECT_TRUE(s["per_texel_cost_ratio_largest_over_smallest"].is_null());  // one case only
  EXPECT_TRUE(s["per_texel_cpu_ratio_largest_over_smallest"].is_null());
  EXPECT_TRUE(s["tile_excess_growth_mib"].is_null());
  EXPECT_TRUE(s["tile_stage_peak_growth_mib"].is_null());
  EXPECT_EQ(s["aims"]["per_texel_cost_ratio_max"].get<double>(), 1.3);
  EXPECT_EQ(c["meshes"], "memory");
  EXPECT_TRUE(c["mesh_loads"].is_null());
}

// --meshes store: the bake reads the city's meshes from a content store through a cache its plan
// sized (here all of them: they are under kMinMeshCacheBytes).
TEST(BenchTiles, QuickRunReadsItsMeshesFromAStore) {
  int status = -1;
  const nlohmann::json doc =
      cloudgi::bench::RunJson(BENCH_BINARY, "--quick --meshes store", &status);
  ASSERT_TRUE(doc.is_object()) << doc.dump();
  ASSERT_EQ(status, 0) << doc.dump();
  EXPECT_EQ(doc["settings"]["meshes"], "store");
  ASSERT_EQ(doc["cases"].size(), 1u);
  const nlohmann::json& c = doc["cases"][0];
  ASSERT_FALSE(c.contains("error")) << c.dump();
  EXPECT_EQ(c["meshes"], "store");
  EXPECT_GT(c["mesh_blob_mib"].get<double>(), 0.0);
  EXPECT_GT(c["mesh_cache_mib"].get<double>(), 0.0);
  EXPECT_GT(c["mesh_loads"].get<int64_t>(), 0);
}

// Two worlds: the summary's growths are the largest world's figures less the smallest's, and
// the growth by stage covers the stages both worlds' tiles went through.
TEST(BenchTiles, TwoQuickWorldsSummariseTheGrowthByStage) {
  int status = -1;
  const nlohmann::json doc =
      cloudgi::bench::RunJson(BENCH_BINARY, "--quick --sides 60,72", &status);
  ASSERT_TRUE(doc.is_object()) << doc.dump();
  ASSERT_EQ(status, 0) << doc.dump();
  ASSERT_EQ(doc["cases"].size(), 2u);
  const nlohmann::json *lo = &doc["cases"][0], *hi = &doc["cases"][1];
  if ((*lo)["side_m"].get<double>() > (*hi)["side_m"].get<double>()) std::swap(lo, hi);
  const nlohmann::json& s = doc["summary"];
  EXPECT_EQ(s["cases_used"].get<int>(), 2);
  EXPECT_DOUBLE_EQ(s["rss_growth_mib"].get<double>(),
                   (*hi)["peak_rss_mib"].get<double>() - (*lo)["peak_rss_mib"].get<double>());
  EXPECT_DOUBLE_EQ(s["tile_excess_growth_mib"].get<double>(),
                   (*hi)["tile_excess_mib"].get<double>() - (*lo)["tile_excess_mib"].get<double>());
  const nlohmann::json& growth = s["tile_stage_peak_growth_mib"];
  ASSERT_TRUE(growth.is_object()) << s.dump();
  EXPECT_TRUE(growth.contains("direct")) << growth.dump();  // every tile bakes its models
  for (const auto& [stage, peak] : (*hi)["tile_stage_peaks_mib"].items()) {
    if (!(*lo)["tile_stage_peaks_mib"].contains(stage)) {
      EXPECT_FALSE(growth.contains(stage)) << stage;
      continue;
    }
    ASSERT_TRUE(growth.contains(stage)) << stage;
    EXPECT_DOUBLE_EQ(growth[stage].get<double>(),
                     peak.get<double>() - (*lo)["tile_stage_peaks_mib"][stage].get<double>())
        << stage;
  }
}

}  // namespace
