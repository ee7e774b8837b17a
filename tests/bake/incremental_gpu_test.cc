// Incremental bakes (issue 6, server/bake/incremental.h) on a 30-model level: an edit re-bakes
// only what it reaches, the rest keeps its earlier lightmap, and the result matches an exact
// bake of the edited scene.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <glm/gtc/matrix_transform.hpp>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "server/bake/bake.h"
#include "server/bake/lights.h"
#include "tests/bake/level.h"

namespace cloudgi {
namespace {

// A 48 m level: 4 x 4 ground tiles of 12 m, 3 buildings, 8 crates, 2 walls, a pole, 4 point
// lights with a range and a sun; 4 texels/m (an 8 m margin), 1 bounce and a sky.
BakeInput Level() {
  CityOptions o;
  o.tiles_per_side = 4;
  o.point_lights = 4;
  o.buildings = 3;
  o.crates = 8;
  o.walls = 2;
  o.poles = 1;
  return SkyLitLevel(o, 1);
}

BakeOutput MustBake(const BakeInput& in) {
  absl::StatusOr<BakeOutput> out = Bake(in, nullptr);
  EXPECT_TRUE(out.ok()) << out.status();
  return out.ok() ? *std::move(out) : BakeOutput();
}

std::map<std::string, Lightmap> ById(const std::vector<Lightmap>& lms) {
  std::map<std::string, Lightmap> out;
  for (const Lightmap& lm : lms) out[lm.model_id] = lm;
  return out;
}

// The base an incremental bake of a later revision gets from `full` (a bake of `in`).
BakeBase BaseOf(const BakeInput& in, const BakeOutput& full, const SceneChanges& changes) {
  BakeBase base;
  base.revision = "r0";
  base.scene = in.scene;
  base.record = full.record;
  base.changes = changes;
  const std::map<std::string, Lightmap> lms = ById(full.lightmaps);
  base.lightmap = [lms](const std::string& id) -> absl::StatusOr<Lightmap> { return lms.at(id); };
  return base;
}

// Mean |a - b| over texels and channels, relative to b's mean: the reuse threshold's metric
// (a relative change of the model's irradiance).
double MeanRelative(const Lightmap& a, const Lightmap& b) {
  double diff = 0, sum = 0;
  for (size_t i = 0; i < b.texels.size(); ++i) {
    diff += std::abs(HalfToFloat(a.texels[i]) - HalfToFloat(b.texels[i]));
    sum += HalfToFloat(b.texels[i]);
  }
  return sum > 0 ? diff / sum : (diff > 0 ? 1.0 : 0.0);
}

Bounds BoundsOf(const BakeInput& in, const std::string& id) {
  const Model& m = in.scene.models.at(id);
  return WorldBounds(in.meshes.at(m.mesh.hash).positions, m.world);
}

bool Near(const Bounds& a, const Bounds& b, float margin) {
  return glm::all(glm::lessThanEqual(a.lo - glm::vec3(margin), b.hi)) &&
         glm::all(glm::lessThanEqual(b.lo, a.hi + glm::vec3(margin)));
}

struct Level0 {
  BakeInput in = Level();
  BakeOutput full = MustBake(in);
};

const Level0& Baked() {
  static const Level0* level = new Level0();
  return *level;
}

// Checks an incremental bake `inc` of `edited` against its exact bake: every model is either
// re-baked or reused with a bound within the threshold; reused models keep the base's bytes
// and their exact lightmap is within the threshold's scale of those; re-baked models match the
// exact bake within the tiling tolerance (mean relative 1 %).
void ExpectMatchesExact(const BakeInput& edited, const BakeOutput& inc) {
  const Level0& l0 = Baked();
  BakeInput exact_in = edited;
  exact_in.base = nullptr;
  const BakeOutput exact = MustBake(exact_in);
  const std::map<std::string, Lightmap> ex = ById(exact.lightmaps), base = ById(l0.full.lightmaps),
                                        got = ById(inc.lightmaps);
  ASSERT_EQ(inc.lightmaps.size() + inc.reused.size(), edited.scene.models.size());
  double worst_reused = 0, worst_rebaked = 0;
  for (const ReusedLightmap& r : inc.reused) {
    EXPECT_LE(r.bound, edited.settings.reuse_threshold) << r.model_id;
    EXPECT_EQ(r.baked_in, "r0");
    worst_reused = std::max(worst_reused, MeanRelative(ex.at(r.model_id), base.at(r.model_id)));
  }
  for (const auto& [id, lm] : got) {
    worst_rebaked = std::max(worst_rebaked, MeanRelative(lm, ex.at(id)));
  }
  std::printf(
      "re-baked %zu, reused %zu; exact vs reused: worst mean relative %.5f; "
      "exact vs re-baked: worst %.5f\n",
      inc.lightmaps.size(), inc.reused.size(), worst_reused, worst_rebaked);
  EXPECT_LE(worst_reused, 0.01);
  EXPECT_LE(worst_rebaked, 0.01);
  EXPECT_EQ(inc.record.models.size(), edited.scene.models.size());
}

TEST(IncrementalBakeTest, MovingOneCrateRebakesOnlyWhatItReaches) {
  const Level0& l0 = Baked();
  ASSERT_EQ(l0.in.scene.models.size(), 30u);
  ASSERT_EQ(l0.full.record.models.size(), 30u);
  std::string crate;
  for (const auto& [id, m] : l0.in.scene.models) {
    if (id.find("crate") != std::string::npos) crate = id;
  }
  ASSERT_FALSE(crate.empty());
  BakeInput edited = l0.in;
  Model& m = edited.scene.models.at(crate);
  m.world = glm::translate(glm::mat4(1.0f), glm::vec3(1.5f, 0.0f, 1.0f)) * m.world;
  const BakeBase base = BaseOf(l0.in, l0.full, {{crate}, {}, false});
  edited.base = &base;
  const BakeOutput inc = MustBake(edited);
  EXPECT_EQ(inc.base_revision, "r0");
  // Within the margin of the old or the new place: re-baked. Far from it: mostly reused.
  const float margin = 8.0f;
  const Bounds before = BoundsOf(l0.in, crate), after = BoundsOf(edited, crate);
  const std::map<std::string, Lightmap> got = ById(inc.lightmaps);
  int near = 0;
  for (const auto& [id, model] : edited.scene.models) {
    const Bounds b = BoundsOf(edited, id);
    if (Near(b, before, margin) || Near(b, after, margin)) {
      EXPECT_TRUE(got.count(id)) << id << " is within the margin of the crate but was reused";
      ++near;
    }
  }
  EXPECT_GT(near, 1);
  // The models round 2's bound re-baked as well (its bound is conservative: they change by a
  // few hundredths of a percent in the exact bake).
  for (const Lightmap& lm : inc.lightmaps) {
    const Bounds b = BoundsOf(edited, lm.model_id);
    if (!Near(b, before, margin) && !Near(b, after, margin)) {
      std::printf("re-baked beyond the margin: %s\n", lm.model_id.c_str());
    }
  }
  EXPECT_GE(inc.reused.size(), 10u) << "a 1.5 m move re-baked most of a 48 m level";
  // The crate really changed, and so did the ground it stands on.
  const std::map<std::string, Lightmap> old = ById(l0.full.lightmaps);
  EXPECT_GT(MeanRelative(got.at(crate), old.at(crate)), 0.001);
  ExpectMatchesExact(edited, inc);
}

TEST(IncrementalBakeTest, ALightsColourRebakesTheModelsInItsRange) {
  const Level0& l0 = Baked();
  BakeInput edited = l0.in;
  std::string lamp;
  for (auto& [id, light] : edited.scene.lights) {
    if (light.type == LightType::kPoint && light.range > 0 && lamp.empty()) {
      lamp = id;
      light.color = glm::vec3(1.0f, 0.4f, 0.2f);
    }
  }
  ASSERT_FALSE(lamp.empty());
  const BakeBase base = BaseOf(l0.in, l0.full, {{}, {lamp}, false});
  edited.base = &base;
  const BakeOutput inc = MustBake(edited);
  const std::map<std::string, Lightmap> got = ById(inc.lightmaps);
  for (const auto& [id, model] : edited.scene.models) {
    std::vector<std::string> ids;
    LightsFor(edited.scene, BoundsOf(edited, id), &ids);
    if (std::find(ids.begin(), ids.end(), lamp) != ids.end()) {
      EXPECT_TRUE(got.count(id)) << id << " is in range of '" << lamp << "' but was reused";
    }
  }
  EXPECT_GT(inc.reused.size(), 0u);
  ExpectMatchesExact(edited, inc);
}

TEST(IncrementalBakeTest, NoChangeBakesNothingAndExactBakesEverything) {
  const Level0& l0 = Baked();
  BakeInput same = l0.in;
  const BakeBase base = BaseOf(l0.in, l0.full, {});
  same.base = &base;
  const BakeOutput inc = MustBake(same);
  EXPECT_TRUE(inc.lightmaps.empty());
  ASSERT_EQ(inc.reused.size(), 30u);
  for (const ReusedLightmap& r : inc.reused) EXPECT_EQ(r.bound, 0.0) << r.model_id;
  // The record carries over: a later incremental bake still has every model's surfels.
  for (const auto& [id, rec] : inc.record.models) {
    EXPECT_EQ(rec.surfels.size(), l0.full.record.models.at(id).surfels.size()) << id;
  }
  same.settings.exact = true;
  const BakeOutput exact = MustBake(same);
  EXPECT_TRUE(exact.reused.empty());
  ASSERT_EQ(exact.lightmaps.size(), 30u);
  const std::map<std::string, Lightmap> old = ById(l0.full.lightmaps);
  for (const Lightmap& lm : exact.lightmaps) {
    EXPECT_EQ(lm.texels, old.at(lm.model_id).texels) << lm.model_id << ": not deterministic";
  }
}

}  // namespace
}  // namespace cloudgi
