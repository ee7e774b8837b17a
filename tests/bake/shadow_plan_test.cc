// CPU-only tests of the shadow-map planning: resolution rule, caster and receiver culling,
// cube versus perspective choice, and the face frusta the shader's face selection relies on.
#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>
#include <string>
#include <vector>

#include "server/bake/shadow_maps.h"
#include "server/bake/sun_shadow.h"

namespace cloudgi {
namespace {

TEST(ShadowResolutionTest, RuleRoundsAndClamps) {
  // 2 * tan(45 deg) * 5 m * 16 samples/m * 2 = 320 -> 320 (a multiple of 64).
  EXPECT_EQ(ShadowResolution(1.0, 5.0, 16.0, kMaxCubeShadowResolution), 320);
  EXPECT_EQ(ShadowResolution(1.0, 5.1, 16.0, kMaxCubeShadowResolution), 384);  // rounded up
  EXPECT_EQ(ShadowResolution(1.0, 0.1, 16.0, kMaxCubeShadowResolution), kMinShadowResolution);
  EXPECT_EQ(ShadowResolution(1.0, 1e4, 16.0, kMaxCubeShadowResolution), kMaxCubeShadowResolution);
  EXPECT_EQ(ShadowResolution(1.0, 1e30, 1e30, kMaxSpotShadowResolution), kMaxSpotShadowResolution);
}

struct World {
  std::vector<Model> models;
  std::vector<ModelExtent> extents;
  World() { models.reserve(8); }
  void Add(const std::string& id, glm::vec3 lo, glm::vec3 hi, double density, bool casts = true) {
    Model m;
    m.id = id;
    m.casts_shadows = casts;
    models.push_back(m);
    extents.push_back({&models.back(), {lo, hi}, density});
  }
  // The ids of a plan's casters (indices into `extents`).
  std::vector<std::string> Ids(const std::vector<uint32_t>& casters) const {
    std::vector<std::string> ids;
    for (const uint32_t i : casters) ids.push_back(extents.at(i).model->id);
    return ids;
  }
};

TEST(PlanShadowTest, CastersAndReceiversWithinRange) {
  World w;
  w.Add("near", {-1, 0, -1}, {1, 0.1f, 1}, 10);
  w.Add("far", {20, 0, 20}, {21, 1, 21}, 10);
  w.Add("glass", {-0.5f, 1, -0.5f}, {0.5f, 1.1f, 0.5f}, 10, /*casts=*/false);
  Light l;
  l.id = "bulb";
  l.position = {0, 2, 0};
  l.range = 5;
  const ShadowPlan plan = PlanShadow(l, w.extents);
  EXPECT_EQ(plan.faces, 6);
  EXPECT_EQ(w.Ids(plan.casters), std::vector<std::string>({"near"}));
  // Farthest receiver point in range: a corner of "near" at sqrt(1 + 4 + 1) m.
  EXPECT_EQ(plan.resolution, ShadowResolution(1.0, std::sqrt(6.0), 10, kMaxCubeShadowResolution));
  l.range = 0;  // unbounded: every caster
  EXPECT_EQ(w.Ids(PlanShadow(l, w.extents).casters), std::vector<std::string>({"near", "far"}));
}

TEST(PlanShadowTest, NoMapWhenNotNeeded) {
  World w;
  w.Add("floor", {-1, 0, -1}, {1, 0, 1}, 10);
  Light l;
  l.position = {0, 2, 0};
  l.casts_shadows = false;
  EXPECT_EQ(PlanShadow(l, w.extents).faces, 0);
  l.casts_shadows = true;
  l.type = LightType::kDirectional;
  EXPECT_EQ(PlanShadow(l, w.extents).faces, 0);  // the sun's map is a later step
  l.type = LightType::kPoint;
  l.range = 1;  // reaches nothing
  EXPECT_EQ(PlanShadow(l, w.extents).faces, 0);
  World glass;
  glass.Add("glass", {-1, 0, -1}, {1, 0, 1}, 10, /*casts=*/false);
  l.range = 0;
  EXPECT_EQ(PlanShadow(l, glass.extents).faces, 0);  // no caster
}

TEST(PlanShadowTest, SpotIsOneFaceUnlessWide) {
  World w;
  w.Add("floor", {-4, 0, -4}, {4, 0, 4}, 8);
  Light l;
  l.type = LightType::kSpot;
  l.position = {0, 4, 0};
  l.direction = {0, -1, 0};
  l.outer_cone_angle = 0.5f;
  const ShadowPlan narrow = PlanShadow(l, w.extents);
  EXPECT_EQ(narrow.faces, 1);
  // The cone's axis projects to the centre of the face.
  const glm::vec4 axis = narrow.view.view_proj[0] * glm::vec4(0, 0, 0, 1);
  EXPECT_NEAR(axis.x / axis.w, 0.0f, 1e-5f);
  EXPECT_NEAR(axis.y / axis.w, 0.0f, 1e-5f);
  // The outer cone's rim lies inside the frustum.
  const glm::vec4 rim = narrow.view.view_proj[0] * glm::vec4(4 * std::tan(0.5f), 0, 0, 1);
  EXPECT_LT(std::abs(rim.x / rim.w), 1.0f);
  l.outer_cone_angle = 1.3f;
  EXPECT_EQ(PlanShadow(l, w.extents).faces, 6);
}

// Each cube face sees exactly the directions whose major axis is its forward, in front.
TEST(PlanShadowTest, CubeFacesMatchMajorAxes) {
  World w;
  w.Add("room", {-3, -3, -3}, {3, 3, 3}, 8);
  Light l;
  l.position = {0.5f, 1, -0.25f};
  const ShadowPlan plan = PlanShadow(l, w.extents);
  ASSERT_EQ(plan.faces, 6);
  const glm::vec3 dirs[6] = {{1, 0.3f, -0.9f}, {-1, 0.9f, 0.2f}, {0.1f, 1, -0.8f},
                             {0.9f, -1, 0.9f}, {-0.5f, 0.2f, 1}, {0.3f, -0.6f, -1}};
  for (int f = 0; f < 6; ++f) {
    const glm::vec4 clip = plan.view.view_proj[f] * glm::vec4(l.position + dirs[f], 1.0f);
    ASSERT_GT(clip.w, 0) << "face " << f;
    EXPECT_LE(std::abs(clip.x / clip.w), 1.0f) << "face " << f;
    EXPECT_LE(std::abs(clip.y / clip.w), 1.0f) << "face " << f;
    EXPECT_GE(clip.z / clip.w, 0.0f) << "face " << f;
    EXPECT_LE(clip.z / clip.w, 1.0f) << "face " << f;
  }
}

TEST(ShadowBudgetTest, HalvesThenDropsTheLastLights) {
  std::vector<ShadowPlan> plans(3);
  for (int i = 0; i < 3; ++i) {
    plans[i].light_id = std::vector<std::string>{"l0", "l1", "l2"}[i];
    plans[i].faces = 6;
    plans[i].resolution = 1024;
    plans[i].view.params = glm::vec4(6, 1024, 0, 2.0f / 1024);
  }
  EXPECT_TRUE(FitShadowBudget(plans, int64_t{18} << 20).empty());  // 3 x 6 x 1024^2 fits
  EXPECT_EQ(plans[0].resolution, 1024);
  EXPECT_TRUE(FitShadowBudget(plans, int64_t{6} << 20).empty());  // halved once
  for (const ShadowPlan& p : plans) {
    EXPECT_EQ(p.resolution, 512);
    EXPECT_EQ(p.view.params.y, 512.0f);
    EXPECT_FLOAT_EQ(p.view.params.w, 2.0f / 512);
  }
  // 6 x 256^2 = 393216 texels each at the floor: only two fit in 800000.
  EXPECT_EQ(FitShadowBudget(plans, 800000), std::vector<std::string>({"l2"}));
  ASSERT_EQ(plans.size(), 2u);
  EXPECT_EQ(plans[1].resolution, kMinShadowResolution);
}

// The sun: two shadow texels per G-buffer sample of the finest receiver, the map covering every
// model's bounds seen along the sun, and a map over the cache budget coarsened to fit it.
TEST(PlanSunShadowTest, ResolutionFromDensityAndBudget) {
  World w;
  w.Add("ground", {-500, 0, -500}, {500, 0, 500}, 10);
  w.Add("house", {0, 0, 0}, {10, 8, 10}, 20);
  w.Add("glass", {20, 0, 20}, {21, 1, 21}, 40, /*casts=*/false);  // receivers count too
  Light sun;
  sun.id = "sun";
  sun.type = LightType::kDirectional;
  sun.direction = {0, -1, 0};
  sun.source_size = 0.01f;
  const SunShadowPlan plan = PlanSunShadow(sun, w.extents, int64_t{128} << 30);
  EXPECT_EQ(w.Ids(plan.casters), std::vector<std::string>({"ground", "house"}));
  EXPECT_DOUBLE_EQ(plan.wanted_texel, 1.0 / (40 * kSunShadowOversample));
  EXPECT_FALSE(plan.Reduced());
  EXPECT_EQ(plan.width, 160000 + 2 * kSunMapPad);  // 1000 m at 1/160 m
  EXPECT_EQ(plan.height, 160000 + 2 * kSunMapPad);
  EXPECT_FLOAT_EQ(plan.source_radius, 0.005f);
  // The default 1 GiB: 2^28 texels at most, so the texel grows by about 160000 / 16384.
  const SunShadowPlan small =
      PlanSunShadow(sun, w.extents, BakeSettings::kDefaultSunShadowCacheBytes);
  EXPECT_TRUE(small.Reduced());
  EXPECT_LE(small.Bytes(), BakeSettings::kDefaultSunShadowCacheBytes);
  EXPECT_GE(small.Bytes(), BakeSettings::kDefaultSunShadowCacheBytes * 0.98);
  // The frame is orthonormal with forward along the sun.
  EXPECT_NEAR(glm::dot(plan.forward, glm::vec3(0, -1, 0)), 1.0f, 1e-6f);
  EXPECT_NEAR(glm::dot(plan.right, plan.up), 0.0f, 1e-6f);
  EXPECT_NEAR(glm::dot(plan.right, plan.forward), 0.0f, 1e-6f);
  // Every model's bounds project inside the map and the depth range.
  for (const ModelExtent& m : w.extents) {
    for (const glm::vec3 c : {m.bounds.lo, m.bounds.hi}) {
      const double u = (glm::dot(plan.right, c) - plan.origin.x) / plan.texel;
      const double v = (glm::dot(plan.up, c) - plan.origin.y) / plan.texel;
      const double z = glm::dot(plan.forward, c) - plan.depth_origin;
      EXPECT_GE(u, 0);
      EXPECT_LE(u, plan.width);
      EXPECT_GE(v, 0);
      EXPECT_LE(v, plan.height);
      EXPECT_GT(z, 0);
      EXPECT_LT(z, plan.depth_range);
    }
  }
}

TEST(PlanSunShadowTest, NoMapWithoutCastersOrShadows) {
  World w;
  w.Add("glass", {-1, 0, -1}, {1, 0, 1}, 10, /*casts=*/false);
  Light sun;
  sun.type = LightType::kDirectional;
  EXPECT_EQ(PlanSunShadow(sun, w.extents, int64_t{1} << 30).width, 0);
  w.Add("floor", {-1, 0, -1}, {1, 0, 1}, 10);
  EXPECT_GT(PlanSunShadow(sun, w.extents, int64_t{1} << 30).width, 0);
  sun.casts_shadows = false;
  EXPECT_EQ(PlanSunShadow(sun, w.extents, int64_t{1} << 30).width, 0);
  Light point;
  EXPECT_EQ(PlanSunShadow(point, w.extents, int64_t{1} << 30).width, 0);
}

}  // namespace
}  // namespace cloudgi
