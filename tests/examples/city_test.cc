// examples/city: the procedural city (MakeCity) and its glTF writer (WriteGltf).
#include "examples/city/city.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <glm/gtc/matrix_transform.hpp>
#include <map>
#include <string>
#include <vector>

#include "common/gltf_import.h"
#include "examples/city/procedural_mesh.h"
#include "examples/city/write_gltf.h"
#include "server/bake/uv_analysis.h"
#include "server/bake/validate.h"
#include "tests/common/gltf_test_util.h"

namespace cloudgi {
namespace {

using ::testing::HasSubstr;

BakeInput City(float side, float density = 16.0f, uint64_t seed = CityWorldOptions{}.seed) {
  CityWorldOptions o;
  o.side_m = side;
  o.texel_density = density;
  o.seed = seed;
  absl::StatusOr<BakeInput> in = MakeCity(o);
  EXPECT_TRUE(in.ok()) << in.status();
  return in.ok() ? *std::move(in) : BakeInput{};
}

bool StartsWith(const std::string& s, const std::string& prefix) { return s.rfind(prefix, 0) == 0; }
bool Contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// World-space bounds of a model.
struct Box3 {
  glm::vec3 lo{1e30f}, hi{-1e30f};
};
Box3 WorldBox(const BakeInput& in, const Model& m) {
  Box3 b;
  for (const glm::vec3& p : in.meshes.at(m.mesh.hash).positions) {
    const glm::vec3 w = glm::vec3(m.world * glm::vec4(p, 1.0f));
    b.lo = glm::min(b.lo, w);
    b.hi = glm::max(b.hi, w);
  }
  return b;
}

// True when the XZ rectangles of a and b share more than `tolerance` metres along both axes
// (touching edges are fine).
bool OverlapXZ(const Box3& a, const Box3& b, float tolerance = 1e-3f) {
  return std::min(a.hi.x, b.hi.x) - std::max(a.lo.x, b.lo.x) > tolerance &&
         std::min(a.hi.z, b.hi.z) - std::max(a.lo.z, b.lo.z) > tolerance;
}

struct Census {
  int buildings = 0, streets = 0, grounds = 0, trees = 0, planters = 0, lamps = 0;
  int point_lights = 0, suns = 0;
};
Census Count(const BakeInput& in) {
  Census c;
  for (const auto& [id, m] : in.scene.models) {
    c.buildings += Contains(id, "/building_");
    c.streets += StartsWith(id, "street/");
    c.grounds += Contains(id, "/ground");
    c.trees += Contains(id, "/tree_");
    c.planters += Contains(id, "/planter_");
    c.lamps += StartsWith(id, "lamp/");
  }
  for (const auto& [id, l] : in.scene.lights) {
    c.point_lights += l.type == LightType::kPoint;
    c.suns += l.type == LightType::kDirectional;
  }
  return c;
}

TEST(CityWorld, SameOptionsGiveByteIdenticalMeshes) {
  const BakeInput a = City(245), b = City(245);
  ASSERT_GT(a.scene.models.size(), 0u);
  ASSERT_EQ(a.scene.models.size(), b.scene.models.size());
  for (const auto& [id, m] : a.scene.models) {
    ASSERT_EQ(b.scene.models.count(id), 1u) << id;
    const Model& other = b.scene.models.at(id);
    EXPECT_EQ(m.mesh, other.mesh) << id;
    EXPECT_EQ(m.world, other.world) << id;
    EXPECT_EQ(m.material_ids, other.material_ids) << id;
    EXPECT_EQ(EncodeMesh(a.meshes.at(m.mesh.hash)), EncodeMesh(b.meshes.at(other.mesh.hash))) << id;
  }
  ASSERT_EQ(a.scene.lights.size(), b.scene.lights.size());
  for (const auto& [id, l] : a.scene.lights) {
    EXPECT_EQ(l.position, b.scene.lights.at(id).position) << id;
    EXPECT_EQ(l.intensity, b.scene.lights.at(id).intensity) << id;
  }
  // Another seed is another city.
  const BakeInput c = City(245, 16.0f, 12345);
  int differ = 0;
  for (const auto& [id, m] : a.scene.models) {
    auto it = c.scene.models.find(id);
    differ += it == c.scene.models.end() || it->second.mesh != m.mesh;
  }
  EXPECT_GT(differ, static_cast<int>(a.scene.models.size()) / 2);
}

TEST(CityWorld, CountsScaleWithArea) {
  const BakeInput small = City(245), large = City(500);  // 0.06 and 0.25 km^2
  const Census s = Count(small), l = Count(large);
  EXPECT_EQ(small.settings.texel_density, 16.0f);
  // 245 m: 2 x 2 blocks, 3 street lines each way.
  EXPECT_EQ(s.grounds, 4);
  EXPECT_EQ(s.streets, 2 * 3 * 2 + 3 * 3);
  EXPECT_GE(s.buildings, 30);
  EXPECT_GE(s.lamps, 20);
  // 500 m: 4 x 4 blocks, 5 street lines.
  EXPECT_EQ(l.grounds, 16);
  EXPECT_EQ(l.streets, 2 * 5 * 4 + 5 * 5);
  const double area_ratio = (500.0 * 500.0) / (245.0 * 245.0);  // 4.16
  const double model_ratio =
      static_cast<double>(large.scene.models.size()) / small.scene.models.size();
  EXPECT_GT(model_ratio, 0.7 * area_ratio);
  EXPECT_LT(model_ratio, 1.3 * area_ratio);
  const double lamp_ratio = static_cast<double>(l.lamps) / s.lamps;
  EXPECT_GT(lamp_ratio, 0.6 * area_ratio);
  EXPECT_LT(lamp_ratio, 1.4 * area_ratio);
  // One light per lamp plus one sun.
  EXPECT_EQ(s.point_lights, s.lamps);
  EXPECT_EQ(l.point_lights, l.lamps);
  EXPECT_EQ(s.suns, 1);
  EXPECT_EQ(l.suns, 1);
  // At 0.25 km^2 some hundreds of models: on the way to a few thousand at 1 km^2.
  EXPECT_GT(large.scene.models.size(), 400u);
  EXPECT_LT(large.scene.models.size(), 1500u);
}

// Ground is cut per block and per street segment: no ground model much bigger than a block,
// and together they tile the world exactly.
TEST(CityWorld, GroundIsCutIntoBlockSizedModelsThatTileTheWorld) {
  const BakeInput in = City(500);
  double area = 0;
  for (const auto& [id, m] : in.scene.models) {
    if (!StartsWith(id, "street/") && !Contains(id, "/ground")) continue;
    const Box3 b = WorldBox(in, m);
    EXPECT_LE(b.hi.x - b.lo.x, 130.0f) << id;
    EXPECT_LE(b.hi.z - b.lo.z, 130.0f) << id;
    EXPECT_EQ(b.lo.y, 0.0f) << id;
    EXPECT_EQ(b.hi.y, 0.0f) << id;
    EXPECT_GE(b.lo.x, -250.0f) << id;
    EXPECT_LE(b.hi.x, 250.0f) << id;
    area += WorldArea(in.meshes.at(m.mesh.hash), m.world);
  }
  EXPECT_NEAR(area, 500.0 * 500.0, 1.0);
  for (const auto& [id, m] : in.scene.models) {
    if (!StartsWith(id, "street/x_")) continue;
    const Box3 b = WorldBox(in, m);
    EXPECT_GE(b.hi.z - b.lo.z, 10.0f) << id;  // street width
    EXPECT_LE(b.hi.z - b.lo.z, 14.0f) << id;
    EXPECT_GE(b.hi.x - b.lo.x, 80.0f) << id;  // block length
    EXPECT_LE(b.hi.x - b.lo.x, 125.0f) << id;
  }
}

TEST(CityWorld, BuildingsAndParkObjectsStayOffStreetsAndEachOther) {
  const BakeInput in = City(500);
  std::vector<std::pair<std::string, Box3>> objects, streets;
  for (const auto& [id, m] : in.scene.models) {
    if (StartsWith(id, "street/")) streets.push_back({id, WorldBox(in, m)});
    if (Contains(id, "/building_") || Contains(id, "/tree_") || Contains(id, "/planter_")) {
      objects.push_back({id, WorldBox(in, m)});
    }
  }
  ASSERT_GT(objects.size(), 200u);
  int towers = 0;
  for (const auto& [id, b] : objects) {
    if (!Contains(id, "/building_")) continue;
    const float w = b.hi.x - b.lo.x, d = b.hi.z - b.lo.z, h = b.hi.y - b.lo.y;
    EXPECT_GE(std::min(w, d), 7.9f) << id;
    EXPECT_LE(std::max(w, d), 42.0f) << id;
    EXPECT_GE(h, 4.0f) << id;
    EXPECT_LE(h, 135.0f) << id;  // towers up to 130 m plus a roof unit
    EXPECT_EQ(b.lo.y, 0.0f) << id;
    towers += h > 62.0f;
  }
  EXPECT_LT(towers, 20);
  for (size_t i = 0; i < objects.size(); ++i) {
    for (const auto& [sid, s] : streets) {
      EXPECT_FALSE(OverlapXZ(objects[i].second, s)) << objects[i].first << " on " << sid;
    }
    for (size_t k = i + 1; k < objects.size(); ++k) {
      EXPECT_FALSE(OverlapXZ(objects[i].second, objects[k].second))
          << objects[i].first << " and " << objects[k].first;
    }
  }
}

TEST(CityWorld, LampLightsSitAbovePolesOutsideEveryBuilding) {
  const BakeInput in = City(500);
  std::vector<Box3> solids;  // buildings and trees
  for (const auto& [id, m] : in.scene.models) {
    if (Contains(id, "/building_") || Contains(id, "/tree_")) solids.push_back(WorldBox(in, m));
  }
  int lamps = 0;
  for (const auto& [id, l] : in.scene.lights) {
    if (l.type == LightType::kDirectional) {
      EXPECT_TRUE(l.casts_shadows);
      EXPECT_GT(l.intensity, 1000.0f) << "lux";
      EXPECT_LT(l.direction.y, -0.5f) << "the sun shines down";
      continue;
    }
    ++lamps;
    EXPECT_GE(l.range, 15.0f) << id;
    EXPECT_LE(l.range, 25.0f) << id;
    EXPECT_GT(l.intensity, 100.0f) << id;
    EXPECT_GT(l.color.r, l.color.b) << id << " is warm white";
    for (const Box3& b : solids) {
      const bool inside = l.position.x > b.lo.x && l.position.x < b.hi.x && l.position.y > b.lo.y &&
                          l.position.y < b.hi.y && l.position.z > b.lo.z && l.position.z < b.hi.z;
      ASSERT_FALSE(inside) << id << " at " << l.position.x << ", " << l.position.z;
    }
    // Its pole: lamp/NNNN/light -> lamp/NNNN, 6 m tall right below the light.
    ASSERT_TRUE(StartsWith(id, "lamp/") && Contains(id, "/light")) << id;
    const std::string pole_id = id.substr(0, id.size() - std::string("/light").size());
    ASSERT_EQ(in.scene.models.count(pole_id), 1u) << id;
    const Box3 pole = WorldBox(in, in.scene.models.at(pole_id));
    EXPECT_NEAR(pole.hi.x - pole.lo.x, 0.2f, 1e-4f) << pole_id;
    EXPECT_NEAR(pole.hi.y, 6.0f, 1e-4f) << pole_id;
    EXPECT_GT(l.position.y, pole.hi.y) << id;
    EXPECT_LT(l.position.y, pole.hi.y + 1.0f) << id;
    EXPECT_NEAR(l.position.x, 0.5f * (pole.lo.x + pole.hi.x), 1e-3f) << id;
    EXPECT_NEAR(l.position.z, 0.5f * (pole.lo.z + pole.hi.z), 1e-3f) << id;
  }
  // 4 x 4 blocks, 5 street lines each way of 4 segments of ~110 m, a lamp every ~36 m.
  EXPECT_GE(lamps, 100);
  EXPECT_LE(lamps, 160);
  EXPECT_GT(in.scene.environment.sky_radiance.b, 100.0f);
}

TEST(CityWorld, MeshesAreValidAndLightmapUvsDoNotOverlap) {
  for (float density : {16.0f, 4.0f}) {
    const BakeInput in = City(245, density);
    ASSERT_TRUE(ValidateBakeInput(in).ok()) << ValidateBakeInput(in);
    EXPECT_TRUE(RefuseOverlappingUvs(in).ok()) << RefuseOverlappingUvs(in);
    for (const auto& [id, m] : in.scene.models) {
      const MeshData& mesh = in.meshes.at(m.mesh.hash);
      EXPECT_TRUE(ValidateMesh(mesh, id).ok()) << id;
      const int size = LightmapSizeFor(m, mesh, in.settings);
      EXPECT_EQ(FindUvOverlap(mesh, size).texels, 0) << id << " at " << size;
      for (const glm::vec2& uv : mesh.uv1) {
        ASSERT_TRUE(uv.x >= 0 && uv.x <= 1 && uv.y >= 0 && uv.y <= 1) << id;
      }
    }
  }
}

TEST(CityWorld, RefusesBadOptions) {
  CityWorldOptions o;
  o.side_m = 10;
  EXPECT_EQ(MakeCity(o).status().code(), absl::StatusCode::kInvalidArgument);
  o.side_m = 300;
  o.texel_density = 0;
  EXPECT_EQ(MakeCity(o).status().code(), absl::StatusCode::kInvalidArgument);
}

// Writes `in`, imports it back and checks the scene came through unchanged.
void ExpectRoundTrip(const BakeInput& in) {
  testing_util::TempDir dir;
  const std::string path = (dir.path() / "city.gltf").string();
  absl::StatusOr<GltfWriteResult> written = WriteGltf(in, path);
  ASSERT_TRUE(written.ok()) << written.status();
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "city.bin"));
  EXPECT_EQ(static_cast<int64_t>(std::filesystem::file_size(path)), written->gltf_bytes);
  absl::StatusOr<ImportedScene> imported = ImportGltf(path);
  ASSERT_TRUE(imported.ok()) << imported.status();
  const Scene& a = in.scene;
  const Scene& b = imported->scene;

  ASSERT_EQ(a.models.size(), b.models.size());
  for (const auto& [id, m] : a.models) {
    ASSERT_EQ(b.models.count(id), 1u) << id;
    const Model& r = b.models.at(id);
    EXPECT_EQ(r.world, m.world) << id;
    EXPECT_EQ(r.name, m.name) << id;
    EXPECT_EQ(r.material_ids, m.material_ids) << id;
    EXPECT_EQ(r.lightmap_size, m.lightmap_size) << id;
    EXPECT_EQ(r.texel_density, m.texel_density) << id;
    EXPECT_EQ(r.casts_shadows, m.casts_shadows) << id;
    EXPECT_EQ(r.receives_gi, m.receives_gi) << id;
    const MeshData& want = in.meshes.at(m.mesh.hash);
    const MeshData& got = imported->meshes.at(r.mesh.hash);
    EXPECT_EQ(got.positions, want.positions) << id;
    EXPECT_EQ(got.indices, want.indices) << id;
    EXPECT_EQ(got.uv1, want.uv1) << id;
    EXPECT_EQ(got.normals, want.normals) << id;
    ASSERT_EQ(got.primitives.size(), want.primitives.size()) << id;
    EXPECT_EQ(r.mesh, m.mesh) << id << ": the same mesh blob, so the same digest";
    for (const std::string& mat : m.material_ids) {
      if (mat.empty()) continue;
      ASSERT_EQ(b.materials.count(mat), 1u) << mat;
      EXPECT_EQ(b.materials.at(mat).base_color_factor, a.materials.at(mat).base_color_factor)
          << mat;
      EXPECT_EQ(b.materials.at(mat).emissive_factor, a.materials.at(mat).emissive_factor) << mat;
      EXPECT_EQ(b.materials.at(mat).double_sided, a.materials.at(mat).double_sided) << mat;
    }
  }
  ASSERT_EQ(a.lights.size(), b.lights.size());
  for (const auto& [id, l] : a.lights) {
    ASSERT_EQ(b.lights.count(id), 1u) << id;
    const Light& r = b.lights.at(id);
    EXPECT_EQ(r.type, l.type) << id;
    EXPECT_EQ(r.position, l.position) << id;
    EXPECT_EQ(r.range, l.range) << id;
    EXPECT_EQ(r.intensity, l.intensity) << id;
    EXPECT_EQ(r.color, l.color) << id;
    EXPECT_EQ(r.source_size, l.source_size) << id;
    EXPECT_EQ(r.casts_shadows, l.casts_shadows) << id;
    EXPECT_EQ(r.inner_cone_angle, l.inner_cone_angle) << id;
    EXPECT_EQ(r.outer_cone_angle, l.outer_cone_angle) << id;
    EXPECT_LT(glm::length(r.direction - glm::normalize(l.direction)), 1e-6f) << id;
  }
  EXPECT_EQ(b.environment.sky_radiance, a.environment.sky_radiance);
}

TEST(CityGltf, SmallCityRoundTripsThroughTheImporter) {
  const BakeInput in = City(120);
  ASSERT_GT(in.scene.models.size(), 10u);
  ASSERT_GT(in.scene.lights.size(), 2u);
  ExpectRoundTrip(in);
}

// What the city does not use: node extras, a spot light pointing somewhere, a sun straight
// down and another straight up (the half-turn quaternion), an emissive double-sided material.
TEST(CityGltf, ModelFlagsSpotLightsAndMaterialsRoundTrip) {
  BakeInput in;
  Material glow;
  glow.id = "glow";
  glow.base_color_factor = {0.2f, 0.4f, 0.6f, 1.0f};
  glow.emissive_factor = {1.0f, 0.5f, 0.25f};
  glow.emissive_strength = 3.0f;
  glow.double_sided = true;
  in.scene.materials[glow.id] = glow;
  AddMeshModel("box", {"glow"}, MakeMesh(BoxFaces(1, 2, 3), 0.1f),
               glm::translate(glm::mat4(1.0f), glm::vec3(1.5f, 0, -2)), &in);
  AddMeshModel("two/part", {"", "glow"},
               MakeMesh({BoxFaces(1, 1, 1), {{{0, 2, 0}, {1, 0, 0}, {0, 0, -1}}}}, 0.1f),
               glm::rotate(glm::mat4(1.0f), 0.7f, glm::vec3(0, 1, 0)), &in);
  Model& box = in.scene.models.at("box");
  box.lightmap_size = 64;
  box.casts_shadows = false;
  Model& part = in.scene.models.at("two/part");
  part.texel_density = 32.0f;
  part.receives_gi = false;
  Light spot;
  spot.id = "spot";
  spot.type = LightType::kSpot;
  spot.position = {1, 3, 2};
  spot.direction = glm::normalize(glm::vec3(0.3f, -1.0f, 0.2f));
  spot.inner_cone_angle = 0.2f;
  spot.outer_cone_angle = 0.6f;
  spot.range = 7.5f;
  spot.casts_shadows = false;
  in.scene.lights[spot.id] = spot;
  for (float y : {-1.0f, 1.0f}) {
    Light sun;
    sun.id = y < 0 ? "sun/down" : "sun/up";
    sun.type = LightType::kDirectional;
    sun.direction = {0, y, 0};
    sun.intensity = 5000;
    in.scene.lights[sun.id] = sun;
  }
  Light back;  // a light shining along +Z: the half turn
  back.id = "back";
  back.direction = {0, 0, 1};
  in.scene.lights[back.id] = back;
  in.scene.environment.sky_radiance = {0.5f, 0.25f, 0.125f};
  ExpectRoundTrip(in);
}

TEST(CityGltf, RefusesWhatItCannotWriteFaithfully) {
  testing_util::TempDir dir;
  const std::string path = (dir.path() / "x.gltf").string();
  BakeInput in;
  AddMeshModel("same", {""}, MakeMesh(BoxFaces(1, 1, 1), 0.1f), glm::mat4(1.0f), &in);
  Light l;
  l.id = "same";
  in.scene.lights[l.id] = l;
  absl::Status st = WriteGltf(in, path).status();
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(st.message(), HasSubstr("both a model and a light"));
  in.scene.lights.clear();
  Material textured;
  textured.id = "textured";
  textured.base_color_texture = DigestOf("png bytes");
  in.scene.materials[textured.id] = textured;
  st = WriteGltf(in, path).status();
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(st.message(), HasSubstr("texture"));
  in.scene.materials.clear();
  in.scene.models.at("same").material_ids = {"missing"};
  EXPECT_EQ(WriteGltf(in, path).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(std::filesystem::exists(path)) << "nothing is written for a refused scene";
}

}  // namespace
}  // namespace cloudgi
