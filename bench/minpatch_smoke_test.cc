// Runs bench_minpatch --quick and checks the JSON document's shape and what the steps did: the
// edit re-baked part of the level, the repeat came from the action cache, bytes moved both
// ways (never the timings).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "bench/run_json.h"

namespace {

using nlohmann::json;

void ExpectStepShape(const json& step, bool synced) {
  EXPECT_GT(step["bake_s"].get<double>(), 0.0) << step.dump();
  EXPECT_GT(step["bytes_up"].get<int64_t>(), 0) << step.dump();
  EXPECT_GT(step["bytes_down"].get<int64_t>(), 0) << step.dump();
  EXPECT_TRUE(step["files_written"].is_number_integer()) << step.dump();
  if (synced) {
    EXPECT_GE(step["sync_s"].get<double>(), 0.0) << step.dump();
    EXPECT_GE(step["wall_s"].get<double>(), step["bake_s"].get<double>()) << step.dump();
    EXPECT_TRUE(step["bytes_up_by_message"].contains("ScenePatch")) << step.dump();
    EXPECT_TRUE(step["bytes_up_by_message"].contains("BakeRequest")) << step.dump();
  }
}

TEST(BenchMinpatch, QuickRunPrintsOneJsonDocument) {
  int status = -1;
  const json doc = cloudgi::bench::RunJson(BENCH_BINARY, "--quick", &status);
  ASSERT_TRUE(doc.is_object()) << doc.dump();
  ASSERT_FALSE(doc.contains("unparsed")) << doc.dump();
  ASSERT_FALSE(doc.contains("error")) << doc.dump();
  ASSERT_EQ(status, 0) << doc.dump();
  EXPECT_EQ(doc["benchmark"], "minpatch");
  EXPECT_GE(doc["machine"]["nproc"].get<int>(), 1);
  EXPECT_FALSE(doc["machine"]["vulkan_device"].get<std::string>().empty());
  EXPECT_TRUE(doc["settings"]["quick"].get<bool>());
  EXPECT_EQ(doc["settings"]["moved_model"], "crate/07");

  const int models = doc["scene"]["models"].get<int>();
  EXPECT_GT(models, 1);
  EXPECT_GT(doc["scene"]["texels"].get<int64_t>(), 0);
  EXPECT_GE(doc["scene"]["lights"].get<int>(), 1);  // the sun at least

  const json& full = doc["full"];
  ExpectStepShape(full, /*synced=*/true);
  EXPECT_FALSE(full["cached"].get<bool>());
  EXPECT_EQ(full["files_written"].get<int>(), models);
  EXPECT_GT(full["blobs_uploaded"].get<int>(), 0);

  const json& inc = doc["incremental"];
  ExpectStepShape(inc, /*synced=*/true);
  EXPECT_EQ(inc["entities_sent"].get<int>(), 1);   // the moved crate
  EXPECT_EQ(inc["blobs_uploaded"].get<int>(), 0);  // a move changes no mesh
  EXPECT_GT(inc["models_rebaked"].get<int>(), 0);
  EXPECT_LT(inc["models_rebaked"].get<int>(), models);
  EXPECT_EQ(inc["models_rebaked"].get<int>() + inc["models_reused"].get<int>(), models);
  EXPECT_TRUE(inc["base_revision_is_r"].get<bool>());
  EXPECT_GT(inc["changed_lightmaps"].get<int>(), 0);
  EXPECT_GT(inc["changed_lightmap_bytes"].get<int64_t>(), 0);
  EXPECT_EQ(inc["changed_entities"].get<int>(), 1);
  EXPECT_GT(inc["changed_entity_bytes"].get<int64_t>(), 0);
  EXPECT_EQ(inc["files_written"].get<int>(), inc["changed_lightmaps"].get<int>());

  const json& repeat = doc["repeat"];
  EXPECT_TRUE(repeat["cached"].get<bool>()) << repeat.dump();
  EXPECT_EQ(repeat["files_written"].get<int>(), 0);
  EXPECT_GT(repeat["bytes_down"].get<int64_t>(), 0);
  EXPECT_GT(repeat["bake_s"].get<double>(), 0.0);

  const json& exact = doc["exact"];
  EXPECT_GT(exact["bake_s"].get<double>(), 0.0);
  EXPECT_FALSE(exact["cached"].get<bool>());
  EXPECT_GE(exact["max_mean_relative_vs_incremental"].get<double>(), 0.0);
  EXPECT_TRUE(exact["max_mean_relative_reused"].is_number() ||
              exact["max_mean_relative_reused"].is_null());

  EXPECT_EQ(doc["aims"]["incremental_over_full_max"].get<double>(), 0.10);
  EXPECT_EQ(doc["aims"]["bytes_down_over_changed_max"].get<double>(), 1.05);
  EXPECT_EQ(doc["aims"]["bytes_up_per_model"].get<int>(), 100);
  const json& s = doc["summary"];
  EXPECT_TRUE(s["incremental_over_full"]["bake_s"].is_number());
  EXPECT_TRUE(s["incremental_over_full"]["wall_s"].is_number());
  EXPECT_GT(s["bytes_down_over_changed"].get<double>(), 0.0);
  EXPECT_GT(s["bytes_up_over_allowance"].get<double>(), 0.0);
  for (const char* aim : {"time_aim_met", "bytes_down_aim_met", "bytes_up_aim_met"})
    EXPECT_TRUE(s[aim].is_boolean()) << aim;
  EXPECT_TRUE(s["repeat_cached_nothing_written"].get<bool>());
}

}  // namespace
