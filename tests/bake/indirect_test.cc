// Indirect light through Bake() (server/bake/indirect.h): the furnace's geometric series, sky
// light and its occlusion, colour bleeding in the Cornell box, the CPU texel-area raster and the
// K-nearest interpolation. Lightmaps stay small (16²-32², surfels 4²-16² per model): lavapipe.
#include "server/bake/indirect.h"

#include <gtest/gtest.h>

#include <cmath>
#include <glm/gtc/matrix_transform.hpp>
#include <numeric>

#include "common/gltf_import.h"
#include "server/bake/bake.h"
#include "server/gpu/context.h"
#include "tests/bake/test_scenes.h"

namespace cloudgi {
namespace {

using testing::AddLight;
using testing::AddModel;
using testing::Quad;

constexpr float kPi = 3.14159265358979f;

// Six inward-facing quads of side `side` around the origin (Quad's normal +y turned inwards),
// material `material` ("" = default white). `open_top` leaves the ceiling out (a window).
// `outward` turns every quad to face out instead (the outside of a thick-walled room), ids
// prefixed "out_".
void AddRoom(BakeInput& in, float side, const std::string& material, bool open_top = false,
             bool outward = false) {
  const float h = side / 2;
  const glm::mat4 I(1.0f);
  const glm::vec3 x(1, 0, 0), z(0, 0, 1);
  const std::vector<std::pair<std::string, glm::mat4>> walls = {
      {"floor", glm::translate(I, {0, -h, 0})},
      {"ceiling", glm::rotate(glm::translate(I, {0, h, 0}), kPi, x)},
      {"wall_nx", glm::rotate(glm::translate(I, {-h, 0, 0}), -kPi / 2, z)},
      {"wall_px", glm::rotate(glm::translate(I, {h, 0, 0}), kPi / 2, z)},
      {"wall_nz", glm::rotate(glm::translate(I, {0, 0, -h}), kPi / 2, x)},
      {"wall_pz", glm::rotate(glm::translate(I, {0, 0, h}), -kPi / 2, x)},
  };
  for (const auto& [id, world] : walls) {
    if (open_top && id == "ceiling") continue;
    const glm::mat4 flip = outward ? glm::rotate(I, kPi, x) : I;  // same plane, normal reversed
    AddModel(in, outward ? "out_" + id : id, Quad(side), world * flip).material_ids = {material};
  }
}

void AddGrey(BakeInput& in, float albedo) {
  Material& m = in.scene.materials["grey"];
  m.id = "grey";
  m.base_color_factor = glm::vec4(albedo, albedo, albedo, 1.0f);
}

absl::StatusOr<BakeOutput> BakeIt(const BakeInput& in) { return Bake(in, nullptr); }

// Mean red channel over every texel of every lightmap (all models here have equal areas and
// fully covered UVs, so this is the area-weighted mean).
double MeanRed(const BakeOutput& out) {
  double sum = 0;
  int64_t n = 0;
  for (const Lightmap& lm : out.lightmaps) {
    for (int y = 0; y < lm.height; ++y) {
      for (int x = 0; x < lm.width; ++x) sum += lm.At(x, y).r, ++n;
    }
  }
  return sum / static_cast<double>(n);
}

const Lightmap& Find(const BakeOutput& out, const std::string& id) {
  for (const Lightmap& lm : out.lightmaps) {
    if (lm.model_id == id) return lm;
  }
  ADD_FAILURE() << "no lightmap for " << id;
  return out.lightmaps.front();
}

BakeInput FurnaceRoom(int bounces) {
  BakeInput in;
  AddGrey(in, 0.5f);
  AddRoom(in, 2.0f, "grey");
  Light& l = AddLight(in, "bulb", LightType::kPoint);
  l.intensity = 100.0f;
  l.position = {0.1f, 0.2f, -0.15f};
  l.casts_shadows = false;      // nothing inside the room to cast
  in.settings.resolution = 32;  // surfels: 8² per wall
  in.settings.bounces = bounces;
  return in;
}

// Energy conservation in a closed room of uniform albedo ρ: with reciprocity (A_i F_ij = A_j F_ji)
// and Σ_j F_ij = 1, the area-weighted mean of the once-bounced irradiance is ρ times the mean
// direct irradiance, whatever the direct light's distribution. So after k bounces
// mean(total)/mean(direct) = Σ_{i=0..k} ρ^i (1.5, 1.75, 1.875, ... → 1/(1−ρ) = 2).
TEST(IndirectFurnaceTest, AreaWeightedMeanFollowsTheGeometricSeries) {
  absl::StatusOr<BakeOutput> direct = BakeIt(FurnaceRoom(0));
  ASSERT_TRUE(direct.ok()) << direct.status();
  const double e_direct = MeanRed(*direct);
  ASSERT_GT(e_direct, 1.0);
  for (const int k : {1, 2, 3, 16}) {
    absl::StatusOr<BakeOutput> total = BakeIt(FurnaceRoom(k));
    ASSERT_TRUE(total.ok()) << total.status();
    const double want = (1.0 - std::pow(0.5, k + 1)) / (1.0 - 0.5);
    const double got = MeanRed(*total) / e_direct;
    EXPECT_NEAR(got, want, 0.02 * want) << k << " bounces";
    std::printf("furnace: %d bounces: mean(total)/mean(direct) = %.4f (series %.4f)\n", k, got,
                want);
  }
}

// Indirect light keeps bakes bit-identical: the host cuts run on threads over disjoint ranges,
// every sum runs in a fixed order, no float atomics.
TEST(IndirectFurnaceTest, TwoBakesWithBouncesAreBitIdentical) {
  BakeInput in = FurnaceRoom(3);
  absl::StatusOr<BakeOutput> a = BakeIt(in);
  absl::StatusOr<BakeOutput> b = BakeIt(in);
  ASSERT_TRUE(a.ok() && b.ok()) << a.status() << b.status();
  ASSERT_EQ(a->lightmaps.size(), b->lightmaps.size());
  for (size_t i = 0; i < a->lightmaps.size(); ++i) {
    EXPECT_EQ(a->lightmaps[i].texels, b->lightmaps[i].texels) << a->lightmaps[i].model_id;
  }
}

// A lone upward plane under a uniform sky of radiance L sees the sky over its whole
// hemisphere: E = π L, texel = E/π = L.
TEST(IndirectSkyTest, OpenPlaneSeesTheSkyRadiance) {
  BakeInput in;
  AddModel(in, "floor", Quad(4.0f));
  in.settings.resolution = 16;
  in.scene.environment.sky_radiance = {2.0f, 1.0f, 0.5f};
  absl::StatusOr<BakeOutput> out = BakeIt(in);
  ASSERT_TRUE(out.ok()) << out.status();
  const Lightmap& lm = out->lightmaps.at(0);
  for (int y = 0; y < lm.height; ++y) {
    for (int x = 0; x < lm.width; ++x) {
      const glm::vec3 v = lm.At(x, y);
      EXPECT_NEAR(v.r, 2.0f, 0.04f) << x << "," << y;
      EXPECT_NEAR(v.g, 1.0f, 0.02f) << x << "," << y;
      EXPECT_NEAR(v.b, 0.5f, 0.01f) << x << "," << y;
    }
  }
  // Deterministic: a second bake is bit-identical.
  absl::StatusOr<BakeOutput> again = BakeIt(in);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->lightmaps.at(0).texels, lm.texels);
}

// A sealed box under a bright sky: its floor gets at most 0.1 % of what the same floor gets
// with the ceiling removed (the lit control). bounces = 0, so all light inside is sky leaking
// through the gather's micro-buffer.
// Bakes `in` and returns the mean red texel of its model "floor" (-1 when the bake fails).
double FloorMean(const BakeInput& in) {
  absl::StatusOr<BakeOutput> out = BakeIt(in);
  EXPECT_TRUE(out.ok()) << out.status();
  if (!out.ok()) return -1.0;
  const Lightmap& lm = Find(*out, "floor");
  double sum = 0;
  for (int y = 0; y < lm.height; ++y) {
    for (int x = 0; x < lm.width; ++x) sum += lm.At(x, y).r;
  }
  return sum / (lm.width * lm.height);
}

TEST(IndirectSkyTest, SealedBoxDoesNotLeak) {
  auto floor_mean = [](bool open_top) {
    BakeInput in;
    AddRoom(in, 2.0f, "", open_top);
    in.settings.resolution = 32;
    in.scene.environment.sky_radiance = glm::vec3(1000.0f);
    return FloorMean(in);
  };
  const double sealed = floor_mean(false);
  const double window = floor_mean(true);
  std::printf("sky leak: sealed floor %.4f, with window %.4f (ratio %.2e)\n", sealed, window,
              sealed / window);
  EXPECT_GT(window, 100.0);  // the open top subtends a large part of the floor's hemisphere
  EXPECT_GE(sealed, 0.0);
  EXPECT_LE(sealed, 1e-3 * window);
}

// A thick-walled room (inner faces 2 m, outer faces 2.2 m) on a sunlit ground under a bright
// sky: the sun reaches the inside only through the shadow map's gaps and its light bounced off
// the outer walls and the ground only through holes in the gather's micro-buffer. Control: the
// same room with its roof (both ceilings) removed.
TEST(IndirectSkyTest, SealedRoomUnderTheSunDoesNotLeak) {
  auto floor_mean = [](bool open_top) {
    BakeInput in;
    AddRoom(in, 2.0f, "", open_top);
    AddRoom(in, 2.2f, "", open_top, /*outward=*/true);
    AddModel(in, "ground", Quad(12.0f), glm::translate(glm::mat4(1.0f), glm::vec3(0, -1.1f, 0)));
    Light& sun = AddLight(in, "sun", LightType::kDirectional);
    sun.direction = glm::normalize(glm::vec3(0.3f, -1.0f, 0.2f));
    sun.intensity = 100000.0f;  // lux
    in.scene.environment.sky_radiance = glm::vec3(5000.0f);
    in.settings.resolution = 16;
    in.settings.bounces = 2;
    return FloorMean(in);
  };
  const double sealed = floor_mean(false);
  const double window = floor_mean(true);
  std::printf("sun leak: sealed floor %.4f, with window %.4f (ratio %.2e)\n", sealed, window,
              sealed / window);
  EXPECT_GT(window, 1000.0);  // the sun falls through the open roof onto most of the floor
  EXPECT_GE(sealed, 0.0);
  EXPECT_LE(sealed, 1e-3 * window);
}

// World position of each texel centre covered by a TEXCOORD_1 triangle (w = 1), else w = 0.
std::vector<glm::vec4> TexelPositions(const MeshData& mesh, const glm::mat4& world, int size) {
  std::vector<glm::vec4> out(static_cast<size_t>(size) * size, glm::vec4(0.0f));
  testing::ForEachCoveredTexel(mesh, size, [&](size_t t, int, glm::vec3 q) {
    out[t] = glm::vec4(glm::vec3(world * glm::vec4(q, 1)), 1);
  });
  return out;
}

// Colour bleeding: the Cornell box floor next to the red wall (x = −1) is redder than next to
// the green wall (x = +1). The light is white and direct light has R = G, so any R/G difference
// is indirect. Albedo R/G is 9.7 for the red wall and 0.31 for the green one, but the floor
// strip within 0.3 m of a wall is mostly lit directly (the light is overhead), so the ratios
// stay near 1: measured 1.216 (red side) vs 0.891 (green side), i.e. 1.36x. Asserted: red side
// R/G ≥ 1.2 × green side R/G, the red side above 1, the green side below 1.
TEST(IndirectCornellTest, FloorNextToRedWallIsRedder) {
  absl::StatusOr<BakeInput> cornell = testing::ImportForBake(
      std::string(CLOUDGI_SOURCE_DIR) + "/examples/cornell_box/cornell_box.gltf");
  ASSERT_TRUE(cornell.ok()) << cornell.status();
  BakeInput in = std::move(*cornell);
  in.settings.resolution = 32;
  in.settings.indirect_resolution_scale = 0.5f;  // 16² surfels per model
  in.settings.bounces = 2;
  absl::StatusOr<BakeOutput> out = BakeIt(in);
  ASSERT_TRUE(out.ok()) << out.status();
  const Model* floor = nullptr;
  for (const auto& [id, m] : in.scene.models) {
    if (id.find("floor") != std::string::npos) floor = &m;
  }
  ASSERT_NE(floor, nullptr);
  const Lightmap& lm = Find(*out, floor->id);
  const std::vector<glm::vec4> pos =
      TexelPositions(in.meshes.at(floor->mesh.hash), floor->world, lm.width);
  glm::dvec3 red_side(0.0), green_side(0.0);
  for (int y = 0; y < lm.height; ++y) {
    for (int x = 0; x < lm.width; ++x) {
      const glm::vec4 p = pos[static_cast<size_t>(y) * lm.width + x];
      if (p.w == 0 || std::abs(p.z) > 0.7f) continue;  // away from the back wall and the opening
      if (p.x < -0.7f) red_side += glm::dvec3(lm.At(x, y));
      if (p.x > 0.7f) green_side += glm::dvec3(lm.At(x, y));
    }
  }
  ASSERT_GT(red_side.g, 0.0);
  ASSERT_GT(green_side.g, 0.0);
  const double red_ratio = red_side.r / red_side.g, green_ratio = green_side.r / green_side.g;
  std::printf("cornell floor R/G: next to red wall %.3f, next to green wall %.3f\n", red_ratio,
              green_ratio);
  EXPECT_GT(red_ratio, 1.2 * green_ratio);
  EXPECT_GT(red_ratio, 1.0);
  EXPECT_LT(green_ratio, 1.0);
}

// The CPU raster of TEXCOORD_1 gives each covered texel its share of the world area.
TEST(IndirectUnitTest, TexelAreasSumToTheWorldArea) {
  const MeshData quad = Quad(3.0f, 0.25f, 0.75f);  // 9 m² over half the UV side
  const glm::mat4 world = glm::scale(glm::mat4(1.0f), {2.0f, 1.0f, 1.0f});  // 18 m²
  const std::vector<TexelArea> texels = RasteriseTexelAreas(quad, world, 16);
  double sum = 0;
  int covered = 0;
  for (const TexelArea& t : texels) {
    if (t.primitive < 0) continue;
    EXPECT_EQ(t.primitive, 0);
    EXPECT_NEAR(t.area, 18.0f / 64.0f, 1e-5f);  // 8 x 8 texels cover the quad
    sum += t.area, ++covered;
  }
  EXPECT_EQ(covered, 64);
  EXPECT_NEAR(sum, 18.0, 1e-4);
}

// K-nearest: a floor (E = 1) meeting a wall (E = 100) at x = 0. Floor samples next to the wall
// blend only floor surfels (the wall's normal disagrees); a sample between floor surfels gets
// their value exactly when they agree; no agreeing surfel at all gives 0.
TEST(IndirectUnitTest, InterpolationRespectsNormals) {
  absl::StatusOr<gpu::Context> ctx = gpu::Context::Create();
  ASSERT_TRUE(ctx.ok()) << ctx.status();
  std::vector<Surfel> surfels;
  std::vector<glm::vec3> e;
  for (int j = 0; j < 10; ++j) {
    for (int i = 0; i < 10; ++i) {
      Surfel floor;
      floor.position = {0.05f + 0.1f * i, 0.0f, 0.05f + 0.1f * j};
      floor.normal = {0, 1, 0};
      floor.area = 0.01f;
      surfels.push_back(floor), e.push_back(glm::vec3(1.0f));
      Surfel wall = floor;
      wall.position = {0.0f, 0.05f + 0.1f * i, 0.05f + 0.1f * j};
      wall.normal = {1, 0, 0};
      surfels.push_back(wall), e.push_back(glm::vec3(100.0f));
    }
  }
  absl::StatusOr<IndirectLight> light = IndirectLight::FromSurfels(*ctx, surfels, e);
  ASSERT_TRUE(light.ok()) << light.status();
  EXPECT_NEAR(light->Interpolate({0.01f, 0.0f, 0.5f}, {0, 1, 0}).r, 1.0f, 1e-5f);
  EXPECT_NEAR(light->Interpolate({0.0f, 0.01f, 0.5f}, {1, 0, 0}).r, 100.0f, 1e-3f);
  EXPECT_NEAR(light->Interpolate({0.5f, 0.0f, 0.5f}, {0, -1, 0}).r, 0.0f, 1e-6f);
  // Halfway (45°): below the 0.7 threshold for both, so the nearest with dot > 0 is used.
  const glm::vec3 diag = glm::normalize(glm::vec3(1, 1, 0));
  const float v = light->Interpolate({0.2f, 0.049f, 0.55f}, diag).r;
  EXPECT_TRUE(v == 1.0f || v == 100.0f) << v;
}

TEST(IndirectUnitTest, SizeFollowsTheScale) {
  BakeSettings s;
  EXPECT_EQ(IndirectSizeFor(64, s), 16);
  s.indirect_resolution_scale = 0.5f;
  EXPECT_EQ(IndirectSizeFor(64, s), 32);
  EXPECT_EQ(IndirectSizeFor(4, s), 4);  // never below 4
}

}  // namespace
}  // namespace cloudgi
