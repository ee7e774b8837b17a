// Sun (directional light) shadows (issue 3) against analytic answers: a box's shadow on a
// ground plane is the convex hull of its base and its top projected along the sun, a lit plane
// has no acne at steep and grazing angles, a closed box is dark inside, and a map rendered in
// many small tiles (and masked in many chunks) gives the same lightmap as one tile.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <glm/gtc/matrix_transform.hpp>
#include <map>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/lightmap.h"
#include "server/bake/bake.h"
#include "server/bake/lights.h"
#include "server/bake/shadow_maps.h"
#include "server/bake/sun_shadow.h"
#include "server/store/derived_cache.h"
#include "tests/bake/test_scenes.h"

namespace cloudgi {
namespace {

using testing::AddLight;
using testing::AddModel;
using testing::BakeAll;
using testing::BoxWalls;
using testing::ExpectDarkAgainstControl;
using testing::Quad;
using testing::QuadTexelCentre;
using testing::Wall;

constexpr float kPiF = 3.14159265f;

// Unshadowed radiance (cd/m^2) of a white Lambertian texel with normal n under a sun.
float SunRadiance(const Light& sun, glm::vec3 n) {
  return sun.intensity * std::max(0.0f, glm::dot(n, -glm::normalize(sun.direction))) / kPiF;
}

// A closed box [lo, hi] with outward faces, each face in its own cell of a 3 x 2 TEXCOORD_1
// atlas (cells do not touch, so no lightmap overlap).
MeshData Box(glm::vec3 lo, glm::vec3 hi) {
  MeshData m;
  const glm::vec3 c[8] = {{lo.x, lo.y, lo.z}, {hi.x, lo.y, lo.z}, {hi.x, hi.y, lo.z},
                          {lo.x, hi.y, lo.z}, {lo.x, lo.y, hi.z}, {hi.x, lo.y, hi.z},
                          {hi.x, hi.y, hi.z}, {lo.x, hi.y, hi.z}};
  // Corners counter-clockwise seen from outside.
  const int faces[6][4] = {{1, 2, 6, 5}, {0, 4, 7, 3}, {3, 7, 6, 2},
                           {0, 1, 5, 4}, {4, 5, 6, 7}, {0, 3, 2, 1}};
  const glm::vec3 normals[6] = {{1, 0, 0},  {-1, 0, 0}, {0, 1, 0},
                                {0, -1, 0}, {0, 0, 1},  {0, 0, -1}};
  for (int f = 0; f < 6; ++f) {
    const float u0 = (f % 3) / 3.0f + 0.02f, v0 = (f / 3) / 2.0f + 0.02f;
    const float du = 1.0f / 3.0f - 0.04f, dv = 0.5f - 0.04f;
    const glm::vec2 uv[4] = {{u0, v0}, {u0 + du, v0}, {u0 + du, v0 + dv}, {u0, v0 + dv}};
    const uint32_t base = static_cast<uint32_t>(m.positions.size());
    for (int k = 0; k < 4; ++k) {
      m.positions.push_back(c[faces[f][k]]);
      m.normals.push_back(normals[f]);
      m.uv1.push_back(uv[k]);
    }
    for (uint32_t i : {0u, 1u, 2u, 0u, 2u, 3u}) m.indices.push_back(base + i);
  }
  m.primitives = {{0, static_cast<uint32_t>(m.indices.size())}};
  return m;
}

// Point-in-convex-polygon (counter-clockwise or clockwise hull, 2D).
bool InsideConvex(const std::vector<glm::vec2>& hull, glm::vec2 p) {
  int sign = 0;
  for (size_t i = 0; i < hull.size(); ++i) {
    const glm::vec2 a = hull[i], b = hull[(i + 1) % hull.size()];
    const float cross = (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x);
    const int s = cross > 0 ? 1 : (cross < 0 ? -1 : 0);
    if (s == 0) continue;
    if (sign == 0) sign = s;
    if (s != sign) return false;
  }
  return true;
}

// Convex hull (monotone chain) of 2D points.
std::vector<glm::vec2> Hull(std::vector<glm::vec2> pts) {
  std::sort(pts.begin(), pts.end(),
            [](glm::vec2 a, glm::vec2 b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
  std::vector<glm::vec2> h(2 * pts.size());
  size_t k = 0;
  const auto cross = [](glm::vec2 o, glm::vec2 a, glm::vec2 b) {
    return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
  };
  for (size_t i = 0; i < pts.size(); ++i) {
    while (k >= 2 && cross(h[k - 2], h[k - 1], pts[i]) <= 0) --k;
    h[k++] = pts[i];
  }
  for (size_t i = pts.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross(h[k - 2], h[k - 1], pts[i - 1]) <= 0) --k;
    h[k++] = pts[i - 1];
  }
  h.resize(k - 1);
  return h;
}

// A unit box standing on an 8 m ground quad (64^2 texels) under a sun.
struct BoxOnGround {
  static constexpr float kSide = 8.0f;
  static constexpr int kRes = 64;
  glm::vec3 box_lo{-0.8f, 0.0f, -0.6f}, box_hi{0.2f, 1.0f, 0.4f};
  BakeInput in;
  BoxOnGround(glm::vec3 direction, float source_size) {
    in.settings.resolution = kRes;
    AddModel(in, "ground", Quad(kSide));
    AddModel(in, "box", Box(box_lo, box_hi));
    Light& sun = AddLight(in, "sun", LightType::kDirectional);
    sun.direction = glm::normalize(direction);
    sun.intensity = 1000.0f;
    sun.source_size = source_size;
  }
  // The analytic hard shadow on y = 0: the hull of the box's corners projected along the sun.
  std::vector<glm::vec2> Shadow() const {
    const glm::vec3 d = in.scene.lights.at("sun").direction;
    std::vector<glm::vec2> pts;
    for (int k = 0; k < 8; ++k) {
      const glm::vec3 c{(k & 1) ? box_hi.x : box_lo.x, (k & 2) ? box_hi.y : box_lo.y,
                        (k & 4) ? box_hi.z : box_lo.z};
      const glm::vec3 g = c - d * (c.y / d.y);  // along d down to y = 0
      pts.push_back({g.x, g.z});
    }
    return Hull(pts);
  }
};

// Shadowed texels (below half the unshadowed value) against the analytic polygon: IoU.
float ShadowIoU(const BoxOnGround& scene, const Lightmap& ground, int* analytic_count) {
  const Light& sun = scene.in.scene.lights.at("sun");
  const std::vector<glm::vec2> hull = scene.Shadow();
  const float lit = SunRadiance(sun, {0, 1, 0});
  int both = 0, either = 0, analytic = 0;
  for (int y = 0; y < BoxOnGround::kRes; ++y) {
    for (int x = 0; x < BoxOnGround::kRes; ++x) {
      const glm::vec3 p = QuadTexelCentre(BoxOnGround::kSide, BoxOnGround::kRes, x, y);
      const bool want = InsideConvex(hull, {p.x, p.z});
      const bool got = ground.At(x, y).r < 0.5f * lit;
      analytic += want;
      both += want && got;
      either += want || got;
    }
  }
  *analytic_count = analytic;
  return either > 0 ? static_cast<float>(both) / static_cast<float>(either) : 0.0f;
}

TEST(SunShadowTest, BoxShadowMatchesTheAnalyticPolygon) {
  for (const glm::vec3 dir : {glm::vec3(-1.0f, -1.5f, -0.6f), glm::vec3(0.4f, -2.0f, 1.0f)}) {
    for (const float source : {0.0f, 0.0093f}) {  // hard, and the real sun's 0.53 degrees
      const BoxOnGround scene(dir, source);
      std::vector<BakeWarning> warnings;
      const std::map<std::string, Lightmap> lm = BakeAll(scene.in, &warnings);
      ASSERT_EQ(lm.size(), 2u);
      for (const BakeWarning& w : warnings) ADD_FAILURE() << w.entity_id << ": " << w.message;
      int analytic = 0;
      const float iou = ShadowIoU(scene, lm.at("ground"), &analytic);
      EXPECT_GT(analytic, 60);
      EXPECT_GE(iou, 0.95f) << "sun " << dir.x << "," << dir.y << "," << dir.z << " source "
                            << source;
      fprintf(stderr, "sun shadow IoU %.4f (%d analytic texels)\n", iou, analytic);
      // Far from the shadow, the ground gets the full analytic value.
      const Light& sun = scene.in.scene.lights.at("sun");
      const Lightmap& ground = lm.at("ground");
      EXPECT_NEAR(ground.At(BoxOnGround::kRes - 2, 1).r, SunRadiance(sun, {0, 1, 0}),
                  0.01f * SunRadiance(sun, {0, 1, 0}));
    }
  }
}

// A mask's chunks tile the footprint: row-major cores of one step, each region the core and the
// margins (clamped to the map) and never wider than the largest chunk.
TEST(SunShadowTest, MaskChunksTileTheFootprint) {
  const BoxOnGround scene(glm::vec3(-1.0f, -1.5f, -0.6f), 0.02f);
  std::vector<ModelExtent> extents;
  for (const auto& [id, model] : scene.in.scene.models) {
    ASSERT_EQ(scene.in.meshes.count(model.mesh.hash), 1u) << id;
    const MeshData& mesh = scene.in.meshes.at(model.mesh.hash);
    ModelExtent e;
    e.model = &model;
    e.bounds = WorldBounds(mesh.positions, model.world);
    e.density = BoxOnGround::kRes * std::min(scene.in.settings.supersample, 2) /
                static_cast<double>(BoxOnGround::kSide);
    extents.push_back(e);
  }
  const SunShadowPlan plan =
      PlanSunShadow(scene.in.scene.lights.at("sun"), extents, int64_t{1} << 30);
  ASSERT_GT(plan.width, 0);
  const Bounds ground{glm::vec3(-4.0f, 0.0f, -4.0f), glm::vec3(4.0f, 0.0f, 4.0f)};
  for (const int region : {0, 640, 224, 4096}) {
    SetSunMaskRegionForTesting(region);
    const SunMaskGrid g = SunMaskGridFor(plan, ground);
    const int side = region > 0 ? region : kSunMaskRegion;
    EXPECT_EQ(g.step, std::max(64, std::min(side, kSunTileSize) - 2 * kSunMaskMargin));
    ASSERT_EQ(g.chunks.size(), static_cast<size_t>(g.columns) * g.rows) << region;
    ASSERT_FALSE(g.chunks.empty());
    if (region == 640) {  // a few chunks, each over the whole G-buffer
      EXPECT_GT(g.chunks.size(), 1u);
      EXPECT_LE(g.chunks.size(), 4u);
    }
    if (region == 224) {
      EXPECT_GT(g.chunks.size(), 4u);  // binned
    }
    std::printf("mask chunks of %d: %zu\n", region, g.chunks.size());
    int64_t area = 0;
    for (int r = 0; r < g.rows; ++r) {
      for (int c = 0; c < g.columns; ++c) {
        const SunMaskChunk& k = g.chunks[static_cast<size_t>(r) * g.columns + c];
        EXPECT_EQ(k.core.x, g.origin.x + c * g.step);
        EXPECT_EQ(k.core.y, g.origin.y + r * g.step);
        EXPECT_EQ(k.core.z, std::min(k.core.x + g.step, g.end.x));
        EXPECT_EQ(k.core.w, std::min(k.core.y + g.step, g.end.y));
        EXPECT_EQ(k.region.x, std::max(0, k.core.x - kSunMaskMargin));
        EXPECT_EQ(k.region.x + k.region.z, std::min(plan.width, k.core.z + kSunMaskMargin));
        EXPECT_LE(k.region.z, g.step + 2 * kSunMaskMargin);
        EXPECT_LE(k.region.w, g.step + 2 * kSunMaskMargin);
        area += int64_t{k.core.z - k.core.x} * (k.core.w - k.core.y);
      }
    }
    EXPECT_EQ(area, int64_t{g.end.x - g.origin.x} * (g.end.y - g.origin.y));
  }
  SetSunMaskRegionForTesting(0);
  // Bounds beyond the map: no chunk (the mask is all lit).
  const Bounds away{glm::vec3(1e4f), glm::vec3(1e4f + 1.0f)};
  EXPECT_TRUE(SunMaskGridFor(plan, away).chunks.empty());
}

// The mask reads whole-map texels, so how it is chunked (one chunk; a few, each over the whole
// G-buffer; many, binned first, each over its own samples) changes no bit of a lightmap.
TEST(SunShadowTest, MaskChunksGiveTheSameBits) {
  const BoxOnGround scene(glm::vec3(-1.0f, -1.5f, -0.6f), 0.02f);
  SetSunMaskRegionForTesting(4096);
  const std::map<std::string, Lightmap> one = BakeAll(scene.in);
  ASSERT_EQ(one.size(), 2u);
  for (const int region : {640, 224}) {  // 2 x 2 cores of 480 texels; 64 texels: binned
    SetSunMaskRegionForTesting(region);
    const std::map<std::string, Lightmap> chunked = BakeAll(scene.in);
    ASSERT_EQ(chunked.size(), 2u);
    for (const auto& [id, a] : one) {
      EXPECT_EQ(a.texels, chunked.at(id).texels) << id << ", mask chunks of " << region;
    }
  }
  SetSunMaskRegionForTesting(0);
}

// Many 64^2 tiles and mask chunks against one tile: the same lightmaps.
TEST(SunShadowTest, TiledMapMatchesOneTile) {
  const BoxOnGround scene(glm::vec3(-1.0f, -1.5f, -0.6f), 0.02f);
  const std::map<std::string, Lightmap> one = BakeAll(scene.in);
  SetSunTileSizeForTesting(64);
  const std::map<std::string, Lightmap> tiled = BakeAll(scene.in);
  SetSunTileSizeForTesting(0);
  ASSERT_EQ(one.size(), 2u);
  ASSERT_EQ(tiled.size(), 2u);
  int differ = 0;
  for (const auto& [id, a] : one) {
    const Lightmap& b = tiled.at(id);
    for (int y = 0; y < a.height; ++y) {
      for (int x = 0; x < a.width; ++x) {
        const float va = a.At(x, y).r, vb = b.At(x, y).r;
        differ += std::abs(va - vb) > 0.002f * std::max(va, vb) + 1e-6f;
        EXPECT_NEAR(va, vb, 0.02f * std::max(va, vb) + 1e-6f) << id << " texel " << x << "," << y;
      }
    }
  }
  EXPECT_LE(differ, 2) << "texels that differ between tiled and single-tile maps";
}

// A lit plane with nothing above it: no texel darker than the analytic value by more than 1%.
TEST(SunShadowTest, LitPlaneHasNoAcne) {
  constexpr float kSide = 10.0f;
  constexpr int kRes = 64;
  for (const glm::vec3 dir : {glm::vec3(0.3f, -1.0f, 0.2f), glm::vec3(1.0f, -0.09f, 0.3f),
                              glm::vec3(-0.2f, -0.03f, -1.0f)}) {
    for (const float source : {0.0f, 0.0093f, 0.1f}) {
      BakeInput in;
      in.settings.resolution = kRes;
      in.settings.supersample = 2;
      AddModel(in, "floor", Quad(kSide), glm::rotate(glm::mat4(1.0f), 0.3f, glm::vec3(1, 0, 1)));
      Light& sun = AddLight(in, "sun", LightType::kDirectional);
      sun.direction = glm::normalize(dir);
      sun.intensity = 1000.0f;
      sun.source_size = source;
      const glm::vec3 n =
          glm::normalize(glm::vec3(in.scene.models.at("floor").world * glm::vec4(0, 1, 0, 0)));
      const float want = SunRadiance(sun, n);
      const Lightmap lm = BakeAll(in).at("floor");
      int bad = 0;
      for (int y = 0; y < kRes; ++y) {
        for (int x = 0; x < kRes; ++x) {
          bad += lm.At(x, y).r < 0.99f * want - 1e-6f;
        }
      }
      EXPECT_EQ(bad, 0) << "sun " << dir.x << "," << dir.y << "," << dir.z << " source " << source
                        << " want " << want;
    }
  }
}

// A closed box under the sun against the same box without the wall facing the sun: every inner
// texel, corners and wall joins included, below 0.1% of the lit control.
TEST(SunShadowTest, ClosedBoxIsDarkInside) {
  constexpr int kRes = 32;
  struct Case {
    glm::vec3 dir;
    const char* removed;
  };
  for (const Case& c :
       {Case{{0.3f, -1.0f, 0.2f}, "ceiling"}, Case{{-1.0f, -0.4f, 0.2f}, "wall_right"}}) {
    for (int supersample : {1, 2}) {
      BakeInput closed_in;
      closed_in.settings.resolution = kRes;
      closed_in.settings.supersample = supersample;
      for (const Wall& w : BoxWalls()) AddModel(closed_in, w.id, Quad(1), w.world);
      Light& sun = AddLight(closed_in, "sun", LightType::kDirectional);
      sun.direction = glm::normalize(c.dir);
      sun.intensity = 1000.0f;
      sun.source_size = 0.0093f;
      BakeInput open_in = closed_in;
      open_in.scene.models.erase(c.removed);
      ExpectDarkAgainstControl(BakeAll(closed_in), BakeAll(open_in), 1.0f, 1e-6f, 2,
                               absl::StrCat("removed ", c.removed, " supersample ", supersample));
    }
  }
}

// A map over the cache budget is coarsened (with a warning) and still shadows.
TEST(SunShadowTest, CacheBudgetCoarsensTheMapWithAWarning) {
  BoxOnGround scene(glm::vec3(-1.0f, -1.5f, -0.6f), 0.0f);
  scene.in.settings.supersample = 4;
  scene.in.settings.resolution = 128;  // 64 samples/m -> 1/128 m texels: ~1030^2 = 4 MiB
  scene.in.settings.sun_shadow_cache_bytes = int64_t{1} << 20;
  std::vector<BakeWarning> warnings;
  const std::map<std::string, Lightmap> lm = BakeAll(scene.in, &warnings);
  ASSERT_EQ(lm.size(), 2u);
  bool warned = false;
  for (const BakeWarning& w : warnings) {
    warned |= w.entity_id == "sun" && w.message.find("reduced") != std::string::npos;
  }
  EXPECT_TRUE(warned);
}

}  // namespace
}  // namespace cloudgi

namespace cloudgi {
namespace {

// The sun map's blocks kept in the derived-data cache are the bits a render gives: a bake from
// the cache equals one without it, and after a box moves only the blocks its footprint meets are
// rendered again, with lightmaps equal to a bake of the moved scene from nothing.
TEST(SunShadowTest, CachedBlocksAreTheBlocksRenderedAgain) {
  SetSunTileSizeForTesting(64);  // blocks of 64^2: the map is ~16 x 16 blocks
  BoxOnGround scene(glm::vec3(-1.0f, -1.5f, -0.6f), 0.0093f);
  AddModel(scene.in, "far box", Box({2.5f, 0, 2.5f}, {3.5f, 1, 3.5f}));
  std::string dir = (std::filesystem::temp_directory_path() / "cloudgi_sun_cache_XXXXXX").string();
  ASSERT_NE(mkdtemp(dir.data()), nullptr);
  absl::StatusOr<DerivedCache> cache = DerivedCache::Open(dir, "test", int64_t{1} << 30);
  ASSERT_TRUE(cache.ok()) << cache.status();
  const auto bake = [](const BakeInput& in, const DerivedCache* derived) {
    BakeInput with = in;
    with.derived = derived;
    absl::StatusOr<BakeOutput> out = Bake(with, nullptr);
    EXPECT_TRUE(out.ok()) << out.status();
    std::map<std::string, std::vector<uint16_t>> texels;
    if (out.ok()) {
      for (const Lightmap& lm : out->lightmaps) texels[lm.model_id] = lm.texels;
    }
    return texels;
  };
  const auto reference = bake(scene.in, nullptr);
  EXPECT_EQ(bake(scene.in, &*cache), reference);  // renders and stores every block
  const int64_t blocks = cache->misses();
  EXPECT_GT(blocks, 100);
  EXPECT_EQ(cache->hits(), 0);
  EXPECT_EQ(bake(scene.in, &*cache), reference) << "every block from the cache";
  EXPECT_EQ(cache->hits(), blocks);
  EXPECT_EQ(cache->misses(), blocks);

  // The near box moves 0.5 m: its old and new footprints' blocks are rendered again.
  Model& box = scene.in.scene.models.at("box");
  box.world = glm::translate(glm::mat4(1.0f), glm::vec3(0.5f, 0, 0));
  const auto moved = bake(scene.in, nullptr);
  EXPECT_NE(moved, reference);
  EXPECT_EQ(bake(scene.in, &*cache), moved);
  const int64_t rendered = cache->misses() - blocks;
  EXPECT_GT(rendered, 0);
  EXPECT_LT(rendered, blocks / 4) << "only the blocks under the box's old and new footprint";
  fprintf(stderr, "sun map: %lld blocks, %lld rendered again after the move\n",
          static_cast<long long>(blocks), static_cast<long long>(rendered));
  SetSunTileSizeForTesting(0);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cloudgi
