#include "bench/city_scene.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <set>
#include <string>

#include "server/bake/uv_analysis.h"
#include "server/bake/validate.h"

namespace cloudgi {
namespace {

using ::testing::HasSubstr;

BakeInput Make(CityOptions o) {
  absl::StatusOr<BakeInput> in = MakeCityScene(o);
  EXPECT_TRUE(in.ok()) << in.status();
  return in.ok() ? *std::move(in) : BakeInput{};
}

TEST(CityScene, DefaultIsFiftyValidModelsWithoutUvOverlaps) {
  CityOptions o = CityOptions::Default();
  o.point_lights = 100;
  const BakeInput in = Make(o);
  ASSERT_EQ(in.scene.models.size(), 50u);
  EXPECT_TRUE(ValidateBakeInput(in).ok()) << ValidateBakeInput(in);
  for (const auto& [id, model] : in.scene.models) {
    const MeshData& mesh = in.meshes.at(model.mesh.hash);
    const int size = LightmapSizeFor(model, mesh, in.settings);
    EXPECT_EQ(FindUvOverlap(mesh, size).texels, 0) << id << " at " << size;
    for (const glm::vec2& uv : mesh.uv1) {
      EXPECT_TRUE(uv.x >= 0 && uv.x <= 1 && uv.y >= 0 && uv.y <= 1) << id;
    }
  }
}

TEST(CityScene, DefaultHasAboutOneMillionTexels) {
  const int64_t texels = CityTexels(Make(CityOptions::Default()));
  EXPECT_GT(texels, 900'000);
  EXPECT_LT(texels, 1'100'000);
}

// Counter-clockwise triangles seen from where the vertex normal points (glTF front faces).
TEST(CityScene, TrianglesWindAroundTheirNormals) {
  const BakeInput in = Make(CityOptions::Quick());
  for (const auto& [id, model] : in.scene.models) {
    const MeshData& m = in.meshes.at(model.mesh.hash);
    for (size_t i = 0; i < m.indices.size(); i += 3) {
      const glm::vec3 a = m.positions[m.indices[i]], b = m.positions[m.indices[i + 1]],
                      c = m.positions[m.indices[i + 2]];
      const glm::vec3 n = glm::normalize(glm::cross(b - a, c - a));
      EXPECT_NEAR(glm::dot(n, m.normals[m.indices[i]]), 1.0f, 1e-4f) << id << " triangle " << i / 3;
    }
  }
}

TEST(CityScene, LightsHaveGameRangesAndOneSun) {
  CityOptions o = CityOptions::Default();
  o.point_lights = 100;
  const BakeInput in = Make(o);
  ASSERT_EQ(in.scene.lights.size(), 101u);
  int suns = 0;
  for (const auto& [id, l] : in.scene.lights) {
    if (l.type == LightType::kDirectional) {
      ++suns;
      continue;
    }
    EXPECT_GE(l.range, 3.0f) << id;
    EXPECT_LE(l.range, 15.0f) << id;
    EXPECT_GT(l.intensity, 0.0f) << id;
  }
  EXPECT_EQ(suns, 1);
}

TEST(CityScene, DeterministicAndGeometryIndependentOfLightCount) {
  CityOptions one = CityOptions::Default(), hundred = CityOptions::Default();
  hundred.point_lights = 100;
  const BakeInput a = Make(one), b = Make(one), c = Make(hundred);
  ASSERT_EQ(a.scene.models.size(), c.scene.models.size());
  for (const auto& [id, model] : a.scene.models) {
    EXPECT_EQ(model.mesh, b.scene.models.at(id).mesh) << id;
    EXPECT_EQ(model.mesh, c.scene.models.at(id).mesh) << id;
    EXPECT_EQ(model.world, c.scene.models.at(id).world) << id;
  }
  // The first light of the 1-light case is also in the 100-light case.
  const Light& l1 = a.scene.lights.at("light/point_000");
  EXPECT_EQ(l1.position, c.scene.lights.at("light/point_000").position);
  EXPECT_EQ(a.meshes.size(), b.meshes.size());
}

TEST(CityScene, RefusesBadOptionsAndCrowdedLevels) {
  CityOptions bad = CityOptions::Default();
  bad.texel_density = 0;
  EXPECT_EQ(MakeCityScene(bad).status().code(), absl::StatusCode::kInvalidArgument);
  CityOptions crowded = CityOptions::Quick();
  crowded.buildings = 500;
  const absl::Status st = MakeCityScene(crowded).status();
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(st.message(), HasSubstr("too crowded"));
}

}  // namespace
}  // namespace cloudgi
