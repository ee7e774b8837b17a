// Runs bench_direct_lights --quick and checks the JSON document's shape (never its timings).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "bench/run_json.h"

namespace {

TEST(BenchDirectLights, QuickRunPrintsOneJsonDocument) {
  int status = -1;
  const nlohmann::json doc = cloudgi::bench::RunJson(BENCH_BINARY, "--quick --lights 1,2", &status);
  ASSERT_TRUE(doc.is_object()) << doc.dump();
  ASSERT_FALSE(doc.contains("unparsed")) << doc.dump();
  ASSERT_EQ(status, 0) << doc.dump();
  EXPECT_EQ(doc["benchmark"], "direct_lights");
  EXPECT_GE(doc["machine"]["nproc"].get<int>(), 1);
  EXPECT_FALSE(doc["machine"]["vulkan_device"].get<std::string>().empty());
  EXPECT_EQ(doc["scene"]["models"].get<int>(), 12);
  ASSERT_EQ(doc["cases"].size(), 2u);
  const int expected_lights[] = {1, 2};
  for (int i = 0; i < 2; ++i) {
    const nlohmann::json& c = doc["cases"][i];
    EXPECT_FALSE(c.contains("error")) << c.dump();
    EXPECT_EQ(c["lights"].get<int>(), expected_lights[i]);
    EXPECT_EQ(c["lights_total"].get<int>(), expected_lights[i] + 1);  // + the sun
    EXPECT_EQ(c["texels"], doc["scene"]["texels"]);
    EXPECT_GT(c["wall_s"].get<double>(), 0.0);
    EXPECT_GT(c["texels_per_s"].get<double>(), 0.0);
    EXPECT_GT(c["peak_rss_mib"].get<double>(), 1.0);
  }
  EXPECT_TRUE(doc["time_ratio_100_over_1"].is_null());  // no 100-light case asked for
  EXPECT_TRUE(doc["time_ratio_max_over_min_lights"]["ratio"].is_number());
}

}  // namespace
