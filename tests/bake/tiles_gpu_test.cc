// Tiled indirect light (issue 5): a small game level baked in tiles matches its single-tile bake
// per texel, texels next to tile borders are no worse than interior ones, and the result does
// not depend on where the grid starts.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "server/bake/bake.h"
#include "server/bake/lights.h"
#include "server/bake/seams.h"
#include "tests/bake/level.h"

namespace cloudgi {
namespace {

// A 36 m level (3 x 3 ground tiles of 12 m, buildings, crates, walls, a pole), a sun, a sky
// and point lights, at 4 texels/m, 2 bounces.
BakeInput Level() {
  CityOptions o;
  o.point_lights = 4;
  o.buildings = 4;
  o.crates = 5;
  o.walls = 2;
  o.poles = 1;
  return SkyLitLevel(o, 2);
}

std::vector<Lightmap> BakeLevel(const BakeInput& in, const BakeProgressFn& progress = nullptr) {
  absl::StatusOr<BakeOutput> out = Bake(in, progress);
  EXPECT_TRUE(out.ok()) << out.status();
  return out.ok() ? out->lightmaps : std::vector<Lightmap>();
}

struct Difference {
  double mean = 0, p99 = 0;                   // relative, over every texel of every model
  double border_mean = 0, interior_mean = 0;  // texels of models within 3 m of a tile border
};

// Relative difference per texel, |a - b| / max(b, 1% of b's mean), luminance-like (r + g + b).
Difference Compare(const std::vector<Lightmap>& a, const std::vector<Lightmap>& b,
                   const BakeInput& in, float tile, glm::vec2 origin) {
  double sum_b = 0;
  int64_t n = 0;
  for (const Lightmap& lm : b) {
    for (int y = 0; y < lm.height; ++y) {
      for (int x = 0; x < lm.width; ++x) {
        const glm::vec3 v = lm.At(x, y);
        sum_b += v.r + v.g + v.b, ++n;
      }
    }
  }
  const double floor = 0.01 * sum_b / static_cast<double>(n);
  std::vector<double> all;
  double border = 0, interior = 0;
  int64_t n_border = 0, n_interior = 0;
  size_t index = 0;
  for (const auto& [id, model] : in.scene.models) {
    const Bounds bb = WorldBounds(in.meshes.at(model.mesh.hash).positions, model.world);
    // Distance of the model's centre to the nearest grid line (x or z).
    auto to_line = [&](float c, float o) {
      const float f = std::fmod(c - o, tile);
      const float r = f < 0 ? f + tile : f;
      return std::min(r, tile - r);
    };
    const float d = std::min(to_line(0.5f * (bb.lo.x + bb.hi.x), origin.x),
                             to_line(0.5f * (bb.lo.z + bb.hi.z), origin.y));
    const Lightmap &la = a[index], &lb = b[index];
    ++index;
    for (int y = 0; y < la.height; ++y) {
      for (int x = 0; x < la.width; ++x) {
        const glm::vec3 va = la.At(x, y), vb = lb.At(x, y);
        const double tb = vb.r + vb.g + vb.b;
        const double rel = std::abs((va.r + va.g + va.b) - tb) / std::max(tb, floor);
        all.push_back(rel);
        (d < 3.0f ? border : interior) += rel;
        ++(d < 3.0f ? n_border : n_interior);
      }
    }
  }
  Difference out;
  for (double r : all) out.mean += r;
  out.mean /= static_cast<double>(all.size());
  std::sort(all.begin(), all.end());
  out.p99 = all[static_cast<size_t>(0.99 * static_cast<double>(all.size() - 1))];
  out.border_mean = n_border ? border / static_cast<double>(n_border) : 0;
  out.interior_mean = n_interior ? interior / static_cast<double>(n_interior) : 0;
  return out;
}

TEST(TiledBakeTest, TilesMatchTheSingleTileBakeAndTheGridOrigin) {
  const BakeInput whole = Level();
  const std::vector<Lightmap> reference = BakeLevel(whole);
  ASSERT_FALSE(reference.empty());
  constexpr float kTile = 12.0f, kMargin = 6.0f;
  for (const glm::vec2 origin : {glm::vec2(0.0f), glm::vec2(5.0f, -3.0f)}) {
    BakeInput tiled = whole;
    tiled.settings.tile_size = kTile;
    tiled.settings.tile_margin = kMargin;
    tiled.settings.tile_origin = origin;
    const std::vector<Lightmap> got = BakeLevel(tiled);
    ASSERT_EQ(got.size(), reference.size());
    const Difference d = Compare(got, reference, whole, kTile, origin);
    std::printf(
        "tiles of %.0f m, margin %.0f m, origin (%.0f, %.0f): mean relative difference %.4f, "
        "p99 %.4f; models near tile borders %.4f, interior %.4f\n",
        kTile, kMargin, origin.x, origin.y, d.mean, d.p99, d.border_mean, d.interior_mean);
    EXPECT_LE(d.mean, 0.01);
    EXPECT_LE(d.p99, 0.05);
    EXPECT_LE(d.border_mean, std::max(2.0 * d.interior_mean, 0.01));
  }
}

// A tiled bake that reads its meshes through a MeshSource (as a worker does with a large scene),
// with a cache that holds one mesh at a time, bakes the same lightmaps bit for bit as one whose
// input holds them; the plan would keep them all here (they are under kMinMeshCacheBytes).
// Bit for bit, model by model.
void ExpectSameLightmaps(const std::vector<Lightmap>& got, const std::vector<Lightmap>& reference) {
  ASSERT_EQ(got.size(), reference.size());
  for (size_t i = 0; i < got.size(); ++i) {
    EXPECT_EQ(got[i].model_id, reference[i].model_id);
    EXPECT_TRUE(got[i].texels == reference[i].texels) << got[i].model_id;
  }
}

TEST(TiledBakeTest, MeshesReadFromASourceBakeTheSameLightmaps) {
  BakeInput held = Level();
  held.settings.tile_size = 12.0f;
  held.settings.tile_margin = 6.0f;
  const std::vector<Lightmap> reference = BakeLevel(held);
  ASSERT_FALSE(reference.empty());
  BakeInput streamed = held;
  const std::map<std::string, MeshData> meshes = std::move(streamed.meshes);
  streamed.meshes.clear();
  MeshSource source(
      [&meshes](const Digest& d) -> absl::StatusOr<MeshData> {
        const auto it = meshes.find(d.hash);
        if (it == meshes.end()) return absl::NotFoundError(d.hash);
        return it->second;
      },
      0);
  streamed.mesh_source = &source;
  streamed.settings.mesh_cache_bytes = 1;
  ExpectSameLightmaps(BakeLevel(streamed), reference);
  EXPECT_EQ(source.cache_bytes(), 1);
  // Every stage read the meshes again: validation, the plan, the casters, the surfels, ...
  EXPECT_GT(source.loads(), 4 * static_cast<int64_t>(meshes.size()));
  std::printf("%zu meshes, %lld loads with a one-mesh cache\n", meshes.size(),
              static_cast<long long>(source.loads()));
}

// Device memory in pages of its own (every buffer and image, BakeSettings::
// mapped_memory_min_bytes 1) or in the driver's heap (never) bakes the same bits.
TEST(TiledBakeTest, DeviceMemoryMappedOrNotBakesTheSameLightmaps) {
  BakeInput never = Level();
  never.settings.tile_size = 12.0f;
  never.settings.tile_margin = 6.0f;
  never.settings.mapped_memory_min_bytes = -1;
  const std::vector<Lightmap> reference = BakeLevel(never);
  ASSERT_FALSE(reference.empty());
  BakeInput all = never;
  all.settings.mapped_memory_min_bytes = 1;
  ExpectSameLightmaps(BakeLevel(all), reference);
}

// The far field merged into clusters five times coarser than the bake's default, so that they
// form in this small level (at the default 0.1 they start ~40 m from a tile), still matches.
TEST(TiledBakeTest, FarFieldClustersKeepTheTiledBakeWithinTolerance) {
  const BakeInput whole = Level();
  const std::vector<Lightmap> reference = BakeLevel(whole);
  ASSERT_FALSE(reference.empty());
  constexpr float kTile = 12.0f, kMargin = 3.0f;
  double mean[2] = {0, 0};
  for (const float ratio : {0.0f, 0.5f}) {
    BakeInput tiled = whole;
    tiled.settings.tile_size = kTile;
    tiled.settings.tile_margin = kMargin;
    tiled.settings.far_cluster_ratio = ratio;
    // Every event carries the tiles done so far: never decreasing, all done at the end.
    int tile_events = 0, last_done = 0, total = -1;
    const std::vector<Lightmap> got = BakeLevel(tiled, [&](const BakeProgress& p) {
      EXPECT_GE(p.tiles_done, last_done) << p.stage;
      last_done = p.tiles_done;
      if (total < 0) total = p.tiles_total;  // planned before the first event
      EXPECT_EQ(p.tiles_total, total) << p.stage;
      if (p.stage == "tile") {
        EXPECT_EQ(p.tiles_done, tile_events++);
      }
    });
    EXPECT_GE(total, 2);
    EXPECT_EQ(tile_events, total);
    EXPECT_EQ(last_done, total);
    ASSERT_EQ(got.size(), reference.size());
    const Difference d = Compare(got, reference, whole, kTile, glm::vec2(0.0f));
    std::printf(
        "tiles of %.0f m, margin %.0f m, far clusters %.1f x distance: mean relative difference "
        "%.4f, p99 %.4f\n",
        kTile, kMargin, ratio, d.mean, d.p99);
    EXPECT_LE(d.mean, 0.01);
    EXPECT_LE(d.p99, 0.05);
    mean[ratio > 0] = d.mean;
  }
  EXPECT_LE(mean[1], mean[0] + 0.005);  // the clusters add little to the margin's own error
}

// With a lightmap sink and a record sink (as a worker bakes) a tiled bake hands over every
// lightmap once, the bits it returns without them, seams stitched, then the record entry by
// entry, the bytes of the record it returns without them, and returns neither itself; a sink's
// error ends the bake.
TEST(TiledBakeTest, SinksTakeEveryLightmapAndTheRecordWithTheSameBits) {
  BakeInput in = Level();
  in.settings.tile_size = 12.0f;
  in.settings.tile_margin = 6.0f;
  absl::StatusOr<std::vector<SeamEdge>> seams = FindSeams(in);
  ASSERT_TRUE(seams.ok()) << seams.status();
  ASSERT_FALSE(seams->empty());  // so the sink sees lightmaps as the stitch leaves them
  absl::StatusOr<BakeOutput> whole = Bake(in, nullptr);
  ASSERT_TRUE(whole.ok()) << whole.status();
  const std::vector<Lightmap>& reference = whole->lightmaps;
  ASSERT_FALSE(reference.empty());
  std::map<std::string, Lightmap> got;
  in.lightmap_sink = [&](Lightmap lm) {
    const std::string id = lm.model_id;
    EXPECT_TRUE(got.emplace(id, std::move(lm)).second) << id << " handed over twice";
    return absl::OkStatus();
  };
  // The record's entries follow, in id order: together they are the record's bytes.
  std::string record = EncodeBakeRecordHeader(static_cast<uint32_t>(in.scene.models.size()));
  std::string last_id;
  in.record_sink = [&](const std::string& id, RecordedModel entry) {
    EXPECT_EQ(got.size(), reference.size()) << "a record entry before the last lightmap";
    EXPECT_LT(last_id, id);
    last_id = id;
    record += EncodeBakeRecordEntry(id, entry);
    return absl::OkStatus();
  };
  absl::StatusOr<BakeOutput> out = Bake(in, nullptr);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_TRUE(out->lightmaps.empty());
  EXPECT_TRUE(out->record.models.empty());
  EXPECT_TRUE(record == EncodeBakeRecord(whole->record));
  ASSERT_EQ(got.size(), reference.size());
  int64_t texels = 0;
  for (const Lightmap& r : reference) {
    texels += int64_t{r.width} * r.height;
    ASSERT_TRUE(got.count(r.model_id)) << r.model_id;
    EXPECT_TRUE(got[r.model_id].texels == r.texels) << r.model_id;
  }
  EXPECT_EQ(out->texels, texels);
  EXPECT_EQ(whole->record.models.size(), reference.size());
  in.lightmap_sink = nullptr;
  in.record_sink = [](const std::string&, RecordedModel) {
    return absl::ResourceExhaustedError("the disk is full");
  };
  EXPECT_EQ(Bake(in, nullptr).status().code(), absl::StatusCode::kResourceExhausted);
  in.lightmap_sink = [](Lightmap) { return absl::DataLossError("the store is full"); };
  const absl::StatusOr<BakeOutput> failed = Bake(in, nullptr);
  EXPECT_EQ(failed.status().code(), absl::StatusCode::kDataLoss) << failed.status();
}

}  // namespace
}  // namespace cloudgi
