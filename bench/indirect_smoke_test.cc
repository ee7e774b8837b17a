// Runs bench_indirect --quick (Cornell box at 16² and 32² per model, 1 bounce) and checks the
// JSON document's shape and that the surfel count grows with the resolution (never timings).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "bench/run_json.h"

namespace {

nlohmann::json RunBench(const std::string& flags, int* status) {
  return cloudgi::bench::RunJson(BENCH_BINARY, flags, status);
}

TEST(BenchIndirect, QuickRunPrintsOneJsonDocument) {
  int status = -1;
  const nlohmann::json doc = RunBench("--quick", &status);
  ASSERT_TRUE(doc.is_object()) << doc.dump();
  ASSERT_FALSE(doc.contains("unparsed")) << doc.dump();
  ASSERT_EQ(status, 0) << doc.dump();
  EXPECT_EQ(doc["benchmark"], "indirect");
  EXPECT_NE(doc["command"].get<std::string>().find("--quick"), std::string::npos);
  EXPECT_GE(doc["machine"]["nproc"].get<int>(), 1);
  EXPECT_FALSE(doc["machine"]["vulkan_device"].get<std::string>().empty());
  EXPECT_EQ(doc["scene"]["bounces"].get<int>(), 1);
  ASSERT_EQ(doc["cases"].size(), 2u);
  const int expected_resolution[] = {16, 32};
  for (int i = 0; i < 2; ++i) {
    const nlohmann::json& c = doc["cases"][i];
    ASSERT_FALSE(c.contains("error")) << c.dump();
    const int res = expected_resolution[i];
    EXPECT_EQ(c["resolution"].get<int>(), res);
    EXPECT_EQ(c["lightmap_size"].get<int>(), res);
    const int64_t models = c["models"].get<int64_t>();
    EXPECT_GE(models, 5);  // floor, ceiling, back wall, red and green walls at least
    EXPECT_EQ(c["texels"].get<int64_t>(), models * res * res);
    EXPECT_GT(c["surfels"].get<int64_t>(), 0);
    ASSERT_EQ(c["octree_s"].size(), 1u);  // one per bounce
    ASSERT_EQ(c["gather_s"].size(), 1u);
    EXPECT_DOUBLE_EQ(c["octree_s_total"].get<double>(), c["octree_s"][0].get<double>());
    EXPECT_DOUBLE_EQ(c["gather_s_total"].get<double>(), c["gather_s"][0].get<double>());
    EXPECT_GT(c["gather_s_total"].get<double>(), 0.0);
    EXPECT_GT(c["surfel_creation_s"].get<double>(), 0.0);
    const double wall = c["wall_s"].get<double>();
    EXPECT_GT(wall, c["gather_s_total"].get<double>() + c["octree_s_total"].get<double>());
    EXPECT_GT(c["texels_per_s"].get<double>(), 0.0);
    EXPECT_GT(c["peak_rss_mib"].get<double>(), 1.0);
    EXPECT_GT(c["cpu_user_s"].get<double>() + c["cpu_sys_s"].get<double>(), 0.0);
  }
  // 16² -> 4² and 32² -> 8² surfel rasters per model (indirect scale 0.25): more surfels.
  EXPECT_GT(doc["cases"][1]["surfels"].get<int64_t>(), doc["cases"][0]["surfels"].get<int64_t>());
  EXPECT_EQ(doc["fit"]["cases_used"].get<int>(), 2);
  EXPECT_TRUE(doc["fit"]["exponent_total"].is_number());
  EXPECT_TRUE(doc["fit"]["exponent_gather"].is_number());
  EXPECT_DOUBLE_EQ(doc["fit"]["target_exponent"].get<double>(), 1.2);
}

TEST(BenchIndirect, BadFlagIsRefusedWithUsage) {
  int status = -1;
  const nlohmann::json doc = RunBench("--bounces 17", &status);
  EXPECT_NE(status, 0);
  EXPECT_TRUE(doc.is_null() || doc.contains("unparsed")) << doc.dump();  // nothing on stdout
}

}  // namespace
