// The bake's plan and memory budget (issue 5, server/bake/memory_plan.h): CPU only, before any
// Vulkan work. A budget too small is refused with RESOURCE_EXHAUSTED naming --memory-budget; a
// budget that does not fit the whole scene tiles it, and every plan fits the budget it was
// made for.
#include "server/bake/memory_plan.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>

#include "common/machine.h"
#include "common/status_macros.h"
#include "examples/city/city.h"
#include "server/bake/bake.h"
#include "server/bake/bake_record.h"
#include "server/bake/indirect.h"
#include "server/bake/sun_shadow.h"
#include "server/bake/uv_analysis.h"
#include "tests/bake/test_scenes.h"

namespace cloudgi {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

constexpr int64_t kMiB = int64_t{1} << 20;

// A 245 m city (0.06 km²: ~180 models, ~36 lamps, a sun, a sky) at 1 texel/m, 2 bounces.
BakeInput City() {
  CityWorldOptions o;
  o.side_m = 245.0f;
  o.texel_density = 1.0f;
  absl::StatusOr<BakeInput> in = MakeCity(o);
  EXPECT_TRUE(in.ok()) << in.status();
  in->settings.bounces = 2;
  in->settings.min_size = 4;
  return *in;
}

absl::StatusOr<BakePlan> Plan(const BakeInput& in) {
  ASSIGN_OR_RETURN(const SceneFacts facts, ReadSceneFacts(in));
  return PlanBake(in, facts);
}

TEST(MemoryPlanTest, AGenerousBudgetBakesUntiledWithTheSunAsAsked) {
  BakeInput in = City();
  in.settings.memory_budget_bytes = int64_t{64} << 30;
  absl::StatusOr<BakePlan> plan = Plan(in);
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_FALSE(plan->tiled);
  ASSERT_EQ(plan->tiles.size(), 1u);
  EXPECT_EQ(plan->tiles[0].owned.size(), in.scene.models.size());
  EXPECT_EQ(plan->sun_cache_bytes, in.settings.sun_shadow_cache_bytes);
  EXPECT_GT(plan->memory.sun_cache, 0);
  EXPECT_GT(plan->memory.tile_solve, 0);
  EXPECT_LE(plan->memory.Peak(), plan->memory_budget);
}

// The largest raster in flight counts one sun mask chunk while a shadowed sun lights it
// (sun_shadow.h, kSunMaskChunkBytes): 4 bytes a texel of a chunk of at most kSunMaskRegion².
TEST(MemoryPlanTest, TheLargestRasterCountsASunMaskChunk) {
  BakeInput in = City();
  in.settings.memory_budget_bytes = int64_t{64} << 30;
  absl::StatusOr<BakePlan> with_sun = Plan(in);
  ASSERT_TRUE(with_sun.ok()) << with_sun.status();
  for (auto& [id, light] : in.scene.lights) {
    if (light.type == LightType::kDirectional) light.casts_shadows = false;
  }
  absl::StatusOr<BakePlan> unshadowed = Plan(in);
  ASSERT_TRUE(unshadowed.ok()) << unshadowed.status();
  EXPECT_EQ(kSunMaskChunkBytes, int64_t{kSunMaskRegion} * kSunMaskRegion * 4);
  EXPECT_EQ(with_sun->memory.raster - unshadowed->memory.raster, kSunMaskChunkBytes);
}

// A model's raster counts the indirect light added to each chunk (IndirectLight::AddTo): a band of
// rows of read-back positions and normals, and one value per texel on the CPU and the GPU.
TEST(MemoryPlanTest, TheLargestRasterCountsTheIndirectLightsAddition) {
  BakeInput in;
  in.settings.resolution = 512;
  in.settings.supersample = 2;
  in.settings.bounces = 0;
  in.settings.memory_budget_bytes = int64_t{64} << 30;
  testing::AddModel(in, "floor", testing::Quad(10.0f));
  absl::StatusOr<BakePlan> direct = Plan(in);
  ASSERT_TRUE(direct.ok()) << direct.status();
  in.settings.bounces = 1;
  absl::StatusOr<BakePlan> bounced = Plan(in);
  ASSERT_TRUE(bounced.ok()) << bounced.status();
  // One chunk of 1024² samples (512 texels at 2×2), read back 32 texel rows (64 samples) at a time.
  const int64_t band = 1024 * (IndirectLight::kAddBandTexelRows * 2) * 4 * 16;
  EXPECT_EQ(bounced->memory.raster - direct->memory.raster, band + int64_t{512} * 512 * 2 * 16);
}

TEST(MemoryPlanTest, ATighterBudgetTilesTheWorldAndStillFits) {
  BakeInput in = City();
  in.settings.memory_budget_bytes = int64_t{64} << 30;
  absl::StatusOr<BakePlan> whole = Plan(in);
  ASSERT_TRUE(whole.ok()) << whole.status();
  // What 64 m tiles need: less than the untiled bake.
  BakeInput tiles = in;
  tiles.settings.tile_size = 64.0f;
  absl::StatusOr<BakePlan> tiled = Plan(tiles);
  ASSERT_TRUE(tiled.ok()) << tiled.status();
  ASSERT_LT(tiled->memory.Peak(), whole->memory.Peak());
  // A budget between the two: the automatic plan tiles (64 m or wider), with the sun as asked.
  in.settings.memory_budget_bytes = tiled->memory.Peak();
  absl::StatusOr<BakePlan> plan = Plan(in);
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_TRUE(plan->tiled) << plan->memory.Describe();
  EXPECT_GE(plan->tile_size, 64.0f);
  EXPECT_EQ(plan->sun_cache_bytes, in.settings.sun_shadow_cache_bytes);
  EXPECT_GE(plan->tiles.size(), 2u);
  EXPECT_LE(plan->memory.Peak(), in.settings.memory_budget_bytes) << plan->memory.Describe();
  EXPECT_LT(plan->memory.tile_solve, whole->memory.tile_solve);
  // The default margin: 4 coarse surfel spacings, 32 m at exactly 1 texel/m (the models'
  // median density is near that).
  EXPECT_NEAR(plan->tile_margin, DefaultTileMargin(1.0, in.settings), 0.2 * 32.0);
  // Every model is owned by exactly one tile.
  std::vector<int> owners(in.scene.models.size(), 0);
  for (const Tile& t : plan->tiles) {
    for (size_t m : t.owned) ++owners[m];
  }
  EXPECT_EQ(std::count(owners.begin(), owners.end(), 1), static_cast<long>(owners.size()));
}

TEST(MemoryPlanTest, ABudgetTooSmallForOneTileIsRefusedNamingTheSetting) {
  BakeInput in = City();
  in.settings.memory_budget_bytes = 100 * kMiB;  // under the runtime alone
  absl::StatusOr<BakePlan> plan = Plan(in);
  ASSERT_EQ(plan.status().code(), absl::StatusCode::kResourceExhausted) << plan.status();
  EXPECT_THAT(plan.status().message(), HasSubstr("--memory-budget"));
  EXPECT_THAT(plan.status().message(), HasSubstr("100 MiB"));
  EXPECT_THAT(plan.status().message(), HasSubstr("runtime"));  // the breakdown

  // Bake() refuses the same way before it opens a Vulkan device (this test needs none).
  absl::StatusOr<BakeOutput> out = Bake(in, nullptr);
  ASSERT_EQ(out.status().code(), absl::StatusCode::kResourceExhausted) << out.status();
  EXPECT_THAT(out.status().message(), HasSubstr("--memory-budget"));

  // An explicit tile size that cannot fit names it too.
  in.settings.tile_size = 64.0f;
  plan = Plan(in);
  ASSERT_EQ(plan.status().code(), absl::StatusCode::kResourceExhausted) << plan.status();
  EXPECT_THAT(plan.status().message(), HasSubstr("--tile-size"));
  EXPECT_THAT(plan.status().message(), HasSubstr("tiles of 64 m"));
}

// A tiled bake's finished lightmaps and record entries wait in its spill file through the tiles
// (lightmap_spill.h), so the plan counts them only at the end, where the tiles' surfels, coarse
// cloud and rasters are gone; an untiled bake holds them through its one tile.
TEST(MemoryPlanTest, ATiledBakesLightmapsAndRecordsWaitInItsSpillFile) {
  BakeInput in = City();
  in.settings.memory_budget_bytes = int64_t{64} << 30;
  absl::StatusOr<BakePlan> whole = Plan(in);
  ASSERT_TRUE(whole.ok()) << whole.status();
  ASSERT_FALSE(whole->tiled);
  const MemoryEstimate& w = whole->memory;
  EXPECT_FALSE(w.lightmaps_spilled || w.records_spilled);
  ASSERT_GT(w.lightmaps, 0);
  ASSERT_GT(w.records, 0);
  EXPECT_EQ(w.Peak(), w.Held() + w.lightmaps + w.records + w.coarse_cloud +
                          std::max(w.coarse_solve, w.tile_solve) + w.raster);
  EXPECT_THAT(w.Describe(), Not(HasSubstr("spill")));

  in.settings.tile_size = 64.0f;
  absl::StatusOr<BakePlan> tiled = Plan(in);
  ASSERT_TRUE(tiled.ok()) << tiled.status();
  ASSERT_TRUE(tiled->tiled);
  const MemoryEstimate& t = tiled->memory;
  EXPECT_TRUE(t.lightmaps_spilled && t.records_spilled);
  EXPECT_FALSE(t.records_streamed);  // no record sink: BakeOutput::record holds them at the end
  EXPECT_EQ(t.Tiles(),
            t.Held() + t.coarse_cloud + std::max(t.coarse_solve, t.tile_solve) + t.raster);
  EXPECT_EQ(t.End(), t.Held() + t.lightmaps + t.records);
  EXPECT_EQ(t.Peak(), std::max(t.Tiles(), t.End()));
  EXPECT_THAT(t.Describe(), HasSubstr("lightmaps and bake records in the spill file"));

  // With a record sink the entries leave the spill one at a time.
  in.record_sink = [](const std::string&, RecordedModel) { return absl::OkStatus(); };
  tiled = Plan(in);
  ASSERT_TRUE(tiled.ok()) << tiled.status();
  EXPECT_TRUE(tiled->memory.records_streamed);
  EXPECT_EQ(tiled->memory.End(), tiled->memory.Held() + tiled->memory.lightmaps);

  // An incremental bake's later rounds read the entries baked so far: they stay in memory,
  // with the earlier bake's record (twice the bytes).
  BakeBase base;
  in.base = &base;
  absl::StatusOr<BakePlan> incremental = Plan(in);
  ASSERT_TRUE(incremental.ok()) << incremental.status();
  const MemoryEstimate& i = incremental->memory;
  EXPECT_TRUE(i.lightmaps_spilled);
  EXPECT_FALSE(i.records_spilled || i.records_streamed);
  EXPECT_EQ(i.records, 2 * t.records);
  EXPECT_EQ(i.Tiles(), i.Held() + i.records + i.coarse_cloud +
                           std::max(i.coarse_solve, i.tile_solve) + i.raster);
  EXPECT_THAT(i.Describe(), HasSubstr("lightmaps in the spill file"));
}

// Over the budget, the sun maps move to temporary files at the resolution asked; when even
// the blocks being rendered do not fit, the bake is refused before it starts. (A coarser map
// in memory would cost more: its blocks render in the same batch and its texels stay.)
TEST(MemoryPlanTest, TheSunCacheGoesToDiskThenTheBakeIsRefused) {
  BakeInput in = City();
  in.settings.bounces = 0;  // direct light only: nothing to tile, the sun cache is what gives
  in.scene.environment.sky_radiance = glm::vec3(0.0f);
  in.settings.texel_density = 8.0f;
  in.settings.memory_budget_bytes = int64_t{64} << 30;
  absl::StatusOr<BakePlan> full = Plan(in);
  ASSERT_TRUE(full.ok()) << full.status();
  EXPECT_FALSE(full->sun_on_disk);
  const int64_t without_sun = full->memory.Peak() - full->memory.sun_cache;
  ASSERT_GT(full->memory.sun_cache, 256 * kMiB) << full->memory.Describe();

  in.settings.memory_budget_bytes = without_sun + full->memory.sun_cache / 2;
  absl::StatusOr<BakePlan> disk = Plan(in);
  ASSERT_TRUE(disk.ok()) << disk.status();
  EXPECT_FALSE(disk->tiled);
  EXPECT_TRUE(disk->sun_on_disk);
  EXPECT_EQ(disk->sun_cache_bytes, in.settings.sun_shadow_cache_bytes);  // full resolution
  EXPECT_LT(disk->memory.sun_cache, full->memory.sun_cache / 16);        // only the blocks rendered
  EXPECT_GT(disk->memory.sun_cache, 0);
  EXPECT_LE(disk->memory.Peak(), in.settings.memory_budget_bytes) << disk->memory.Describe();

  in.settings.memory_budget_bytes = without_sun + disk->memory.sun_cache - 1;
  absl::StatusOr<BakePlan> refused = Plan(in);
  ASSERT_EQ(refused.status().code(), absl::StatusCode::kResourceExhausted) << refused.status();
  EXPECT_THAT(refused.status().message(), HasSubstr("--memory-budget"));
  EXPECT_THAT(refused.status().message(), HasSubstr("sun cache"));
}

// A tiled bake's memory is set by its tile: a sun map over kSunResidentBytes goes to the
// temporary file even when the budget could hold it, and an untiled bake keeps it in memory.
TEST(MemoryPlanTest, ATiledBakeKeepsALargeSunMapOnDisk) {
  BakeInput in = City();
  in.settings.texel_density = 8.0f;
  in.settings.memory_budget_bytes = int64_t{64} << 30;
  absl::StatusOr<BakePlan> whole = Plan(in);
  ASSERT_TRUE(whole.ok()) << whole.status();
  EXPECT_FALSE(whole->tiled);
  EXPECT_FALSE(whole->sun_on_disk);
  ASSERT_GT(whole->memory.sun_cache, kSunResidentBytes) << whole->memory.Describe();
  in.settings.tile_size = 64.0f;
  absl::StatusOr<BakePlan> tiled = Plan(in);
  ASSERT_TRUE(tiled.ok()) << tiled.status();
  EXPECT_TRUE(tiled->tiled);
  EXPECT_TRUE(tiled->sun_on_disk);
  EXPECT_EQ(tiled->sun_cache_bytes, in.settings.sun_shadow_cache_bytes);  // full resolution
  EXPECT_LT(tiled->memory.sun_cache, kSunResidentBytes) << tiled->memory.Describe();
}

// BakeSettings::sun_resident_bytes moves the line: < 0 puts a small sun map on disk too (as
// bench_tiles compares its worlds), a larger value keeps a large one in memory.
TEST(MemoryPlanTest, TheResidentSunMapLimitIsASetting) {
  BakeInput in = City();
  in.settings.texel_density = 8.0f;
  in.settings.tile_size = 64.0f;
  absl::StatusOr<BakePlan> plan = Plan(in);
  ASSERT_TRUE(plan.ok()) << plan.status();
  ASSERT_TRUE(plan->sun_on_disk);  // the city's maps at 8 texels/m are over kSunResidentBytes
  in.settings.sun_resident_bytes = int64_t{1} << 40;
  plan = Plan(in);
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_FALSE(plan->sun_on_disk);
  in.settings.texel_density = 0.25f;  // a small sun map: kept in memory by default
  in.settings.sun_resident_bytes = 0;
  plan = Plan(in);
  ASSERT_TRUE(plan.ok()) << plan.status();
  ASSERT_TRUE(plan->tiled);
  ASSERT_LT(plan->memory.sun_cache, kSunResidentBytes) << plan->memory.Describe();
  EXPECT_FALSE(plan->sun_on_disk);
  in.settings.sun_resident_bytes = -1;
  plan = Plan(in);
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_TRUE(plan->sun_on_disk);
}

// The two homes of a sun map hold the same texels: rectangles that cross 512^2 blocks, written
// over each other, read back as a plain array would hold them, and unwritten texels read
// "nothing".
TEST(DepthStoreTest, DiskAndMemoryStoresAgree) {
  constexpr int kW = 1100, kH = 700;  // 3 x 2 blocks, the last ones partial
  absl::StatusOr<DepthStore> memory = DepthStore::Create(kW, kH, false);
  absl::StatusOr<DepthStore> disk = DepthStore::Create(kW, kH, true);
  ASSERT_TRUE(memory.ok() && disk.ok()) << memory.status() << disk.status();
  EXPECT_FALSE(memory->on_disk());
  EXPECT_TRUE(disk->on_disk());
  EXPECT_EQ(memory->BytesHeld(), 0);
  std::vector<float> want(size_t{kW} * kH, 1e30f);
  const auto write = [&](int x, int y, int w, int h, float base) {
    std::vector<float> rect(size_t(w) * h);
    for (size_t i = 0; i < rect.size(); ++i) rect[i] = base + static_cast<float>(i) * 0.25f;
    for (int j = 0; j < h; ++j) {
      std::copy_n(&rect[size_t(j) * w], w, &want[size_t(y + j) * kW + x]);
    }
    for (DepthStore* d : {&*memory, &*disk}) ASSERT_TRUE(d->Write(x, y, w, h, rect.data()).ok());
  };
  write(230, 160, 70, 40, 0.0f);      // inside block (0, 0)
  write(480, 500, 100, 60, 1000.0f);  // across four blocks
  write(500, 520, 600, 20, 5000.0f);  // over two of them, to the right edge
  write(0, 512, 512, 188, 9000.0f);   // a whole partial block
  EXPECT_EQ(memory->BytesHeld(), 5 * 512 * 512 * 4) << "block (2, 0) was never written";
  EXPECT_EQ(disk->BytesHeld(), memory->BytesHeld());
  for (const glm::ivec4 r : {glm::ivec4(0, 0, kW, kH), glm::ivec4(470, 490, 300, 100),
                             glm::ivec4(1030, 0, 70, 700), glm::ivec4(200, 140, 100, 60)}) {
    std::vector<float> a(size_t(r.z) * r.w), b(a.size()), expect(a.size());
    for (int j = 0; j < r.w; ++j) {
      std::copy_n(&want[size_t(r.y + j) * kW + r.x], r.z, &expect[size_t(j) * r.z]);
    }
    ASSERT_TRUE(memory->Read(r.x, r.y, r.z, r.w, a.data()).ok());
    ASSERT_TRUE(disk->Read(r.x, r.y, r.z, r.w, b.data()).ok());
    EXPECT_EQ(a, expect) << "memory, rectangle at " << r.x << "," << r.y;
    EXPECT_EQ(b, expect) << "disk, rectangle at " << r.x << "," << r.y;
  }
}

TEST(MemoryPlanTest, TheDefaultBudgetComesFromTheMachine) {
  EXPECT_GT(DefaultBakeMemoryBudget(), 256 * kMiB);
  EXPECT_EQ(DefaultMemoryBudget(int64_t{4} << 30),
            std::min(DefaultMemoryBudget(0), int64_t{2} << 30));
  EXPECT_LE(DefaultMemoryBudget(0, 2), DefaultMemoryBudget(0, 1) / 2 + 1);
}

}  // namespace
}  // namespace cloudgi
