// Shadows of point and spot lights (issue 3) against geometry with known answers: a closed box
// is dark inside, a lit plane has no acne, a spot's occluder shadow lands where the analytic
// projection puts it. Lightmaps are small (32^2-64^2) for lavapipe.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <glm/gtc/matrix_transform.hpp>
#include <map>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/lightmap.h"
#include "server/bake/bake.h"
#include "server/bake/bake_model.h"
#include "server/bake/gbuffer_pass.h"
#include "server/bake/shadow_cache.h"
#include "server/bake/shadow_maps.h"
#include "server/gpu/commands.h"
#include "server/gpu/context.h"
#include "tests/bake/test_scenes.h"

namespace cloudgi {
namespace {

using testing::AddLight;
using testing::AddModel;
using testing::BakeAll;
using testing::BoxWalls;
using testing::ExpectDarkAgainstControl;
using testing::PointRadiance;
using testing::Quad;
using testing::QuadTexelCentre;
using testing::QuadTexelMean;
using testing::Wall;

constexpr int kBoxRes = 32;

BakeInput BoxScene(bool with_ceiling, glm::vec3 light = {0.3f, 3.0f, 0.2f}, int supersample = 1) {
  BakeInput in;
  in.settings.resolution = kBoxRes;
  in.settings.supersample = supersample;
  for (const Wall& w : BoxWalls()) {
    if (with_ceiling || std::string(w.id) != "ceiling") AddModel(in, w.id, Quad(1), w.world);
  }
  Light& l = AddLight(in, "bulb", LightType::kPoint);
  l.position = light;  // default: above, off-centre: the floor and all four walls face it
  l.intensity = 100.0f;
  l.source_size = 0.05f;
  return in;
}

// The closed box against the same box without its ceiling: every inner texel, the rows and
// columns where walls meet included, below 0.1% of the lit control. Lit from above (the
// ceiling occludes) and from the side (a wall occludes; the control keeps its ceiling and
// loses that wall), with one and with 2x2 samples per texel (samples nearer the edges).
void ExpectClosedBoxDark(glm::vec3 light, const char* removed, int supersample) {
  BakeInput closed_in = BoxScene(true, light, supersample);
  BakeInput open_in = closed_in;
  open_in.scene.models.erase(removed);
  ExpectDarkAgainstControl(
      BakeAll(closed_in), BakeAll(open_in), 0.1f, 1e-7f, 3,
      absl::StrCat("light at ", light.x, ",", light.y, ",", light.z, " supersample ", supersample));
}

TEST(ShadowTest, ClosedBoxIsDarkInsideIncludingCorners) {
  for (int supersample : {1, 2}) {
    ExpectClosedBoxDark({0.3f, 3.0f, 0.2f}, "ceiling", supersample);
    ExpectClosedBoxDark({2.5f, 0.6f, -0.4f}, "wall_right", supersample);
  }
}

// The open box: the light sees every inner face through the opening, so all of them, the
// concave corners where they meet included, must match the unshadowed analytic value.
TEST(ShadowTest, OpenBoxHasNoFalseShadowsInConcaveCorners) {
  const BakeInput in = BoxScene(false);
  const std::map<std::string, Lightmap> open = BakeAll(in);
  const Light& l = in.scene.lights.at("bulb");
  for (const Wall& w : BoxWalls()) {
    if (!open.count(w.id)) continue;
    const glm::vec3 n = glm::normalize(glm::vec3(w.world * glm::vec4(0, 1, 0, 0)));
    for (int y = 0; y < kBoxRes; ++y) {
      for (int x = 0; x < kBoxRes; ++x) {
        const glm::vec3 p =
            glm::vec3(w.world * glm::vec4(QuadTexelCentre(1.0f, kBoxRes, x, y), 1.0f));
        const float want = PointRadiance(l, p, n);
        EXPECT_NEAR(open.at(w.id).At(x, y).r, want, 0.01f * want + 1e-5f)
            << w.id << " texel " << x << "," << y;
      }
    }
  }
}

TEST(ShadowTest, LightWithoutShadowsAndNonCastersLeaveTheBoxLit) {
  BakeInput no_shadow = BoxScene(true);
  no_shadow.scene.lights.at("bulb").casts_shadows = false;
  BakeInput no_caster = BoxScene(true);
  no_caster.scene.models.at("ceiling").casts_shadows = false;
  const std::map<std::string, Lightmap> open = BakeAll(BoxScene(false));
  for (const BakeInput* in : {&no_shadow, &no_caster}) {
    const std::map<std::string, Lightmap> got = BakeAll(*in);
    ASSERT_EQ(got.size(), 6u);
    // Only the floor: it sees the light through the ceiling's hole alone.
    const Lightmap& floor = got.at("floor");
    for (int y = 0; y < kBoxRes; ++y) {
      for (int x = 0; x < kBoxRes; ++x) {
        EXPECT_NEAR(floor.At(x, y).r, open.at("floor").At(x, y).r,
                    0.01f * open.at("floor").At(x, y).r + 1e-6f)
            << "texel " << x << "," << y;
      }
    }
  }
}

// A plane lit by lights at steep and grazing angles, with nothing over it: the plane is its own
// caster, and no texel may be darker than the unshadowed analytic value by more than 1%.
TEST(ShadowTest, LitPlaneHasNoAcne) {
  constexpr float kSide = 10.0f;
  constexpr int kRes = 64;
  for (const glm::vec3 position : {glm::vec3(1.0f, 2.0f, 0.5f), glm::vec3(0.3f, 0.25f, -0.2f)}) {
    for (const float source : {0.0f, 0.2f}) {
      BakeInput in;
      in.settings.resolution = kRes;
      AddModel(in, "floor", Quad(kSide));
      Light& l = AddLight(in, "bulb", LightType::kPoint);
      l.position = position;
      l.intensity = 100.0f;
      l.source_size = source;
      const Lightmap lm = BakeAll(in).at("floor");
      for (int y = 0; y < kRes; ++y) {
        for (int x = 0; x < kRes; ++x) {
          const float want =
              QuadTexelMean(kSide, kRes, x, y, in.settings.supersample, [&](glm::vec3 p) {
                return PointRadiance(l, p, {0, 1, 0});
              });
          EXPECT_GE(lm.At(x, y).r, 0.99f * want - 1e-7f)
              << "texel " << x << "," << y << " light at " << position.y << " source " << source;
        }
      }
    }
  }
}

// A spot light 4 m above a floor, an occluder quad (side 1) at 2 m: the shadow is the occluder
// scaled by 4 / (4 - 2) = 2 about the point below the light.
struct SpotScene {
  static constexpr float kSide = 8.0f;
  static constexpr int kRes = 64;
  glm::vec2 occluder_centre{0.5f, 0.25f};  // x, z at height 2
  BakeInput in;
  explicit SpotScene(float source_size) {
    in.settings.resolution = kRes;
    AddModel(in, "floor", Quad(kSide));
    AddModel(
        in, "occluder", Quad(1.0f),
        glm::translate(glm::mat4(1.0f), glm::vec3(occluder_centre.x, 2.0f, occluder_centre.y)));
    Light& l = AddLight(in, "spot", LightType::kSpot);
    l.position = {0, 4, 0};
    l.direction = {0, -1, 0};
    l.outer_cone_angle = 0.8f;
    l.inner_cone_angle = 0.7f;
    l.intensity = 400.0f;
    l.source_size = source_size;
  }
  // The floor texel's unshadowed value: the spot's E/π averaged over the texel's samples.
  float Unshadowed(int x, int y) const {
    const Light& l = in.scene.lights.at("spot");
    return QuadTexelMean(kSide, kRes, x, y, in.settings.supersample, [&](glm::vec3 q) {
      return PointRadiance(l, q, {0, 1, 0});
    });
  }
  // Signed distance (m) of floor point p from the analytic hard shadow square; < 0 inside.
  float ShadowDistance(glm::vec3 p) const {
    const glm::vec2 lo = 2.0f * (occluder_centre - 0.5f), hi = 2.0f * (occluder_centre + 0.5f);
    const glm::vec2 q = glm::abs(glm::vec2(p.x, p.z) - (lo + hi) * 0.5f) - (hi - lo) * 0.5f;
    return std::max(q.x, q.y);
  }
};

TEST(ShadowTest, SpotShadowFallsWhereTheProjectionSays) {
  const SpotScene scene(0.0f);
  const Lightmap lm = BakeAll(scene.in).at("floor");
  constexpr int kRes = SpotScene::kRes;
  constexpr float kMargin = 0.2f;  // metres: 1.6 lightmap texels either side of the edge
  int inside = 0, outside = 0;
  for (int y = 0; y < kRes; ++y) {
    for (int x = 0; x < kRes; ++x) {
      const glm::vec3 p = QuadTexelCentre(SpotScene::kSide, kRes, x, y);
      const float want = scene.Unshadowed(x, y);
      const float got = lm.At(x, y).r;
      const float sd = scene.ShadowDistance(p);
      if (sd < -kMargin) {
        ++inside;
        EXPECT_LE(got, 1e-3f * want + 1e-7f) << "texel " << x << "," << y << " in shadow";
      } else if (sd > kMargin) {
        ++outside;
        EXPECT_NEAR(got, want, 0.01f * want + 1e-6f) << "texel " << x << "," << y << " lit";
      }
    }
  }
  EXPECT_GT(inside, 100);  // the shadow is 2 m x 2 m = 256 texels, less the margins
  EXPECT_GT(outside, 1000);
}

// source_size 0.3 m: by similar triangles the penumbra reaches R = 0.3 * (4 - 2) / 2 = 0.3 m
// either side of the hard edge, and across it the visible fraction of the disk-shaped light is
// that of a disk cut by a straight edge. Dark well inside, fully lit well outside.
TEST(ShadowTest, SourceSizeGivesThePenumbraOfADiskLight) {
  const SpotScene scene(0.3f);
  const Lightmap lm = BakeAll(scene.in).at("floor");
  constexpr int kRes = SpotScene::kRes;
  constexpr float kR = 0.3f;
  int edge = 0;
  float worst = 0;
  for (int y = 0; y < kRes; ++y) {
    for (int x = 0; x < kRes; ++x) {
      const glm::vec3 p = QuadTexelCentre(SpotScene::kSide, kRes, x, y);
      const float want = scene.Unshadowed(x, y);
      const float got = lm.At(x, y).r;
      const float sd = scene.ShadowDistance(p);
      // Along the straight parts of the edge (not near the square's corners).
      const glm::vec2 c = 2.0f * scene.occluder_centre;
      const bool straight = std::min(std::abs(p.x - c.x), std::abs(p.z - c.y)) < 0.5f;
      if (std::abs(sd) < 0.2f && straight) {
        ++edge;
        const float u = sd / kR;
        const float fraction = 0.5f + (std::asin(u) + u * std::sqrt(1 - u * u)) / 3.14159265f;
        worst = std::max(worst, std::abs(got / want - fraction));
        EXPECT_NEAR(got / want, fraction, 0.15f) << "texel " << x << "," << y << " sd " << sd;
      } else if (sd < -0.45f) {
        EXPECT_LE(got, 0.02f * want + 1e-7f) << "texel " << x << "," << y << " umbra";
      } else if (sd > 0.45f) {
        EXPECT_NEAR(got, want, 0.01f * want + 1e-6f) << "texel " << x << "," << y << " lit";
      }
    }
  }
  EXPECT_GT(edge, 20);
  RecordProperty("worst_edge_fraction_error", std::to_string(worst));
  fprintf(stderr, "penumbra: %d edge texels, worst fraction error %.3f\n", edge, worst);
}

// Several shadowed lights and an unshadowed one: each shadow map is rendered once per bake for
// all receivers, the per-light dispatches add up to the sum of one-light bakes, and two bakes
// are bit-identical.
TEST(ShadowTest, ManyLightsAccumulateDeterministically) {
  SpotScene scene(0.1f);
  const std::vector<glm::vec3> bulbs = {{-1, 3, 1}, {2, 2.5f, -1}, {0.5f, 5, 0.5f}};
  for (size_t i = 0; i < bulbs.size(); ++i) {
    Light& l = AddLight(scene.in, absl::StrCat("bulb", i), LightType::kPoint);
    l.position = bulbs[i];
    l.intensity = 50.0f;
    l.source_size = 0.05f;
  }
  AddLight(scene.in, "bulb_plain", LightType::kPoint).casts_shadows = false;
  scene.in.scene.lights.at("bulb_plain").position = {0, 1, 3};
  std::vector<std::string> shadow_events;
  const auto a = Bake(scene.in, [&](const BakeProgress& p) {
    if (p.stage == "shadows") shadow_events.push_back(p.message);
  });
  const auto b = Bake(scene.in, nullptr);
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok()) << b.status();
  ASSERT_EQ(shadow_events.size(), 1u);
  EXPECT_THAT(shadow_events[0], ::testing::StartsWith("4 shadow maps: bulb0 6x"));
  for (size_t i = 0; i < a->lightmaps.size(); ++i) {
    EXPECT_EQ(LightmapDigest(a->lightmaps[i]), LightmapDigest(b->lightmaps[i]));
  }
  // The sum of the bakes with one light each.
  std::vector<float> sum(SpotScene::kRes * SpotScene::kRes, 0.0f);
  for (const auto& [id, light] : scene.in.scene.lights) {
    BakeInput one = scene.in;
    one.scene.lights = {{id, light}};
    const Lightmap lm = BakeAll(one).at("floor");
    for (int i = 0; i < SpotScene::kRes * SpotScene::kRes; ++i) {
      sum[i] += lm.At(i % SpotScene::kRes, i / SpotScene::kRes).r;
    }
  }
  const Lightmap& all = a->lightmaps[0];
  ASSERT_EQ(all.model_id, "floor");
  for (int i = 0; i < SpotScene::kRes * SpotScene::kRes; ++i) {
    const float got = all.At(i % SpotScene::kRes, i / SpotScene::kRes).r;
    EXPECT_NEAR(got, sum[i], 2e-3f * sum[i] + 1e-6f) << "texel " << i;  // half-float rounding
  }
}

BakeInput ThreeBulbBox() {
  BakeInput in = BoxScene(/*with_ceiling=*/false);
  for (const char* id : {"bulb2", "bulb3"}) {
    Light& l = AddLight(in, id, LightType::kPoint);
    l.position = {id[4] == '2' ? -0.3f : 0.3f, 2.0f, 0.3f};
    l.intensity = 50.0f;
  }
  return in;
}

std::vector<float> MapTexels(const gpu::Context& ctx, const gpu::Image& map) {
  std::vector<float> t(size_t{map.width()} * map.height());
  EXPECT_TRUE(gpu::DownloadImage(ctx, map, VK_IMAGE_LAYOUT_GENERAL,
                                 VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT, t.data(),
                                 t.size() * sizeof(float))
                  .ok());
  return t;
}

// The pool of a tiled bake (ShadowMapCache) holds one map here: a second light cannot come in
// while the first is pinned, and once unpinned it takes the first one's image. A map evicted
// and rendered again holds texel for texel what rendering all maps at once gives.
TEST(ShadowMapCacheTest, AMapEvictedAndRenderedAgainHoldsTheSameTexels) {
  BakeInput in = ThreeBulbBox();
  AddLight(in, "unshadowed", LightType::kPoint).casts_shadows = false;
  absl::StatusOr<gpu::Context> ctx = gpu::Context::Create();
  ASSERT_TRUE(ctx.ok()) << ctx.status();
  absl::StatusOr<ShadowMapPass> pass = ShadowMapPass::Create(*ctx);
  absl::StatusOr<TextureCache> textures = TextureCache::Create(*ctx);
  ASSERT_TRUE(pass.ok() && textures.ok());
  std::vector<ModelExtent> extents;
  for (const auto& [id, model] : in.scene.models) {
    extents.push_back(
        {&model, WorldBounds(in.meshes.at(model.mesh.hash).positions, model.world), 64.0});
  }
  absl::StatusOr<CasterGeometry> casters = pass->BuildCasters(*ctx, in, *textures, extents);
  ASSERT_TRUE(casters.ok()) << casters.status();
  absl::StatusOr<ShadowMapPass::Maps> all = pass->Render(*ctx, in.scene, *casters, extents);
  ASSERT_TRUE(all.ok()) << all.status();
  ASSERT_EQ(all->maps.size(), 3u);
  const auto want = [&](const std::string& light) {
    return MapTexels(*ctx, all->maps[all->by_light.at(light)].distance);
  };
  absl::StatusOr<ShadowMapCache> cache =
      ShadowMapCache::Create(*ctx, *pass, in.scene, *casters, extents, nullptr, /*capacity=*/1);
  ASSERT_TRUE(cache.ok()) << cache.status();
  const gpu::Image& first = all->maps[0].distance;
  const int64_t one_map = int64_t{first.width()} * first.height() * 4;
  EXPECT_EQ(cache->capacity(), one_map) << "raised to the largest map";
  EXPECT_TRUE(cache->Has("bulb2"));
  EXPECT_FALSE(cache->Has("unshadowed"));

  absl::StatusOr<int> bulb = cache->Pin("bulb");
  ASSERT_TRUE(bulb.ok()) << bulb.status();
  ASSERT_EQ(*bulb, 0);
  const VkImage image = cache->map(*bulb).handle();
  EXPECT_EQ(MapTexels(*ctx, cache->map(*bulb)), want("bulb"));
  absl::StatusOr<int> blocked = cache->Pin("bulb2");
  ASSERT_TRUE(blocked.ok());
  EXPECT_EQ(*blocked, -1) << "bulb is pinned and the pool holds one map";
  cache->Unpin();
  absl::StatusOr<int> bulb2 = cache->Pin("bulb2");
  ASSERT_TRUE(bulb2.ok() && *bulb2 == 0);
  EXPECT_EQ(cache->map(*bulb2).handle(), image) << "the evicted map's image, rendered into";
  EXPECT_EQ(MapTexels(*ctx, cache->map(*bulb2)), want("bulb2"));
  cache->Unpin();
  absl::StatusOr<int> again = cache->Pin("bulb");
  ASSERT_TRUE(again.ok() && *again == 0);
  EXPECT_EQ(MapTexels(*ctx, cache->map(*again)), want("bulb"));
  absl::StatusOr<int> still = cache->Pin("bulb");  // resident: not rendered again
  ASSERT_TRUE(still.ok() && *still == 0);
  EXPECT_EQ(cache->renders(), 3);
  EXPECT_EQ(cache->peak_bytes(), one_map);
  EXPECT_FALSE(cache->Pin("unshadowed").ok());
}

// End to end: a tiled bake whose pool holds one map at a time (every model is reached by three
// lamps, so each direct-light dispatch is split in three groups, each rendering its map again)
// gives bit for bit the lightmaps of a pool that holds them all.
TEST(ShadowMapCacheTest, ATiledBakeLightsTheSameWithAPoolOfOneMap) {
  BakeInput in = ThreeBulbBox();
  in.settings.bounces = 1;  // surfels are lit through the pool too
  in.settings.tile_size = 0.5f;
  in.settings.tile_margin = 0.25f;
  BakeInput small = in;
  small.settings.shadow_pool_bytes = 1;
  absl::StatusOr<BakeOutput> a = Bake(in, nullptr, nullptr);
  absl::StatusOr<BakeOutput> b = Bake(small, nullptr, nullptr);
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok()) << b.status();
  ASSERT_TRUE(a->plan.tiled);
  EXPECT_GT(a->plan.tiles, 1);
  // Every map fits: each rendered once for the coarse cloud's surfels and once more for the
  // tiles (the pool is emptied while the coarse cloud bounces).
  EXPECT_EQ(a->plan.shadow_renders, 6);
  EXPECT_GT(b->plan.shadow_renders, a->plan.shadow_renders);
  // One map at a time (the largest) against all three.
  EXPECT_LT(b->plan.shadow_peak_bytes, a->plan.shadow_peak_bytes);
  ASSERT_EQ(a->lightmaps.size(), b->lightmaps.size());
  for (size_t i = 0; i < a->lightmaps.size(); ++i) {
    EXPECT_EQ(a->lightmaps[i].model_id, b->lightmaps[i].model_id);
    EXPECT_TRUE(a->lightmaps[i].texels == b->lightmaps[i].texels) << a->lightmaps[i].model_id;
  }
}

// A warm device keeps a bake's maps for the next (ShadowMapPass::Keep): the next bake takes a
// map while its light and casters are unchanged, and renders it again once a caster moves.
TEST(ShadowTest, KeptMapsAreTakenWhileTheirCastersAreUnchanged) {
  BakeInput in = BoxScene(/*with_ceiling=*/false);
  absl::StatusOr<gpu::Context> ctx = gpu::Context::Create();
  ASSERT_TRUE(ctx.ok()) << ctx.status();
  absl::StatusOr<ShadowMapPass> pass = ShadowMapPass::Create(*ctx);
  absl::StatusOr<TextureCache> textures = TextureCache::Create(*ctx);
  ASSERT_TRUE(pass.ok() && textures.ok());
  const auto render = [&](const BakeInput& scene, const ShadowMapPass& with) {
    std::vector<ModelExtent> extents;
    for (const auto& [id, model] : scene.scene.models) {
      extents.push_back(
          {&model, WorldBounds(scene.meshes.at(model.mesh.hash).positions, model.world), 64.0});
    }
    absl::StatusOr<CasterGeometry> casters = with.BuildCasters(*ctx, scene, *textures, extents);
    EXPECT_TRUE(casters.ok()) << casters.status();
    absl::StatusOr<ShadowMapPass::Maps> maps = with.Render(*ctx, scene.scene, *casters, extents);
    EXPECT_TRUE(maps.ok()) << maps.status();
    return *std::move(maps);
  };
  const auto texels = [&](const ShadowMapPass::Maps& maps) {
    std::vector<float> all;
    for (const ShadowMapPass::Map& m : maps.maps) {
      std::vector<float> t(size_t{m.distance.width()} * m.distance.height());
      EXPECT_TRUE(gpu::DownloadImage(*ctx, m.distance, VK_IMAGE_LAYOUT_GENERAL,
                                     VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT, t.data(),
                                     t.size() * sizeof(float))
                      .ok());
      all.insert(all.end(), t.begin(), t.end());
    }
    return all;
  };
  pass->KeepMaps(kKeptShadowMapBytes);
  ShadowMapPass::Maps first = render(in, *pass);
  ASSERT_FALSE(first.maps.empty());
  ASSERT_FALSE(first.maps[0].key.empty());
  const VkImage image = first.maps[0].distance.handle();
  const std::vector<float> rendered = texels(first);
  pass->Keep(std::move(first));
  ShadowMapPass::Maps again = render(in, *pass);
  EXPECT_EQ(pass->kept_taken(), static_cast<int64_t>(again.maps.size()));
  EXPECT_EQ(again.maps[0].distance.handle(), image) << "the same image, not a copy";
  EXPECT_EQ(texels(again), rendered);
  pass->Keep(std::move(again));

  // Every caster of the bulb's map moves: nothing is taken, and the maps are those a pass
  // with nothing kept renders.
  for (auto& [id, model] : in.scene.models) {
    model.world = glm::translate(glm::mat4(1.0f), glm::vec3(0.1f, 0, 0)) * model.world;
  }
  const int64_t before = pass->kept_taken();
  const ShadowMapPass::Maps moved = render(in, *pass);
  EXPECT_EQ(pass->kept_taken(), before);
  absl::StatusOr<ShadowMapPass> fresh = ShadowMapPass::Create(*ctx);
  ASSERT_TRUE(fresh.ok());
  EXPECT_EQ(texels(moved), texels(render(in, *fresh)));
  EXPECT_NE(texels(moved), rendered);
}

// Bakes on a warm device (WarmDevice: passes, kernels and kept shadow maps from earlier bakes)
// give the bits a bake on a device of its own gives, across an edit.
TEST(ShadowTest, AWarmDeviceBakesTheBitsAColdOneDoes) {
  BakeInput in = BoxScene(/*with_ceiling=*/false);
  in.settings.bounces = 1;
  // A second room 20 m off with its own lamp, which the edit below does not reach.
  AddModel(in, "far floor", Quad(2), glm::translate(glm::mat4(1.0f), {20, 0, 0}));
  AddModel(in, "far post", Quad(0.5f),
           glm::translate(glm::mat4(1.0f), {20, 0.5f, 0}) *
               glm::rotate(glm::mat4(1.0f), 1.5707963f, glm::vec3(0, 0, 1)));
  Light& lamp = AddLight(in, "far lamp", LightType::kPoint);
  lamp.position = {20.4f, 1.5f, 0.2f};
  lamp.intensity = 20.0f;
  lamp.range = 4.0f;
  in.scene.lights.at("bulb").range = 6.0f;
  Light& sun = AddLight(in, "sun", LightType::kDirectional);
  sun.direction = glm::normalize(glm::vec3(-0.3f, -1.0f, -0.2f));
  sun.intensity = 200.0f;
  absl::StatusOr<WarmDevice> device = WarmDevice::Open();
  ASSERT_TRUE(device.ok()) << device.status();
  const auto bake = [](const BakeInput& scene, WarmDevice* with) {
    absl::StatusOr<BakeOutput> out = Bake(scene, nullptr, with);
    EXPECT_TRUE(out.ok()) << out.status();
    std::map<std::string, std::vector<uint16_t>> texels;
    for (const Lightmap& lm : out.ok() ? out->lightmaps : std::vector<Lightmap>()) {
      texels[lm.model_id] = lm.texels;
    }
    return texels;
  };
  EXPECT_EQ(bake(in, &*device), bake(in, nullptr));
  const int64_t taken = device->state().passes.shadow.kept_taken();
  const int64_t blocks = device->state().passes.sun.kept_taken();
  // The floor rises 5 cm: the bulb's map changes, the far lamp's does not, and the sun map's
  // frame (the scene's extent across the sun, which the walls keep) stays.
  in.scene.models.at("floor").world =
      glm::translate(glm::mat4(1.0f), glm::vec3(0, 0.05f, 0)) * in.scene.models.at("floor").world;
  EXPECT_EQ(bake(in, &*device), bake(in, nullptr)) << "after the edit";
  EXPECT_EQ(device->state().passes.shadow.kept_taken(), taken + 1) << "the far lamp's map";
  EXPECT_GT(device->state().passes.sun.kept_taken(), blocks) << "the far room's sun blocks";
}

}  // namespace
}  // namespace cloudgi
