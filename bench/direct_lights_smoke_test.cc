// Runs bench_direct_lights --quick and checks the JSON document's shape (never its timings).
#include <gtest/gtest.h>

#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

namespace {

TEST(BenchDirectLights, QuickRunPrintsOneJsonDocument) {
  const std::string command = std::string(BENCH_BINARY) + " --quick --lights 1,2 2>/dev/null";
  FILE* pipe = popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string text;
  char buf[4096];
  for (size_t n; (n = fread(buf, 1, sizeof buf, pipe)) > 0;) text.append(buf, n);
  const int status = pclose(pipe);
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  ASSERT_FALSE(doc.is_discarded()) << text;
  ASSERT_EQ(status, 0) << text;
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
