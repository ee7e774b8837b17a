// Import features on small hand-built files: lights, extras, strips and fans, id rules,
// material extensions.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "absl/strings/escaping.h"
#include "common/gltf_import.h"
#include "tests/common/gltf_test_util.h"

namespace cloudgi {
namespace {

using ::testing::HasSubstr;
using testing_util::TempDir;
using testing_util::TriangleBuffer;
using testing_util::TriangleGltf;
using testing_util::WriteFile;

nlohmann::json Triangle() {
  return TriangleGltf(
      {{"uri", "data:application/octet-stream;base64," + absl::Base64Escape(TriangleBuffer())}});
}

absl::StatusOr<ImportedScene> Import(const TempDir& dir, const nlohmann::json& j,
                                     bool require_uv = true) {
  WriteFile(dir.path() / "scene.gltf", j.dump());
  ImportOptions options;
  options.require_lightmap_uv = require_uv;
  return ImportGltf((dir.path() / "scene.gltf").string(), options);
}

TEST(GltfFeaturesTest, PunctualLightsInWorldSpaceWithExtras) {
  TempDir dir;
  nlohmann::json j = Triangle();
  j["extensionsUsed"] = {"KHR_lights_punctual"};
  j["extensions"]["KHR_lights_punctual"]["lights"] = {
      {{"type", "spot"},
       {"color", {1, 0.5, 0.25}},
       {"intensity", 40},
       {"range", 8},
       {"spot", {{"innerConeAngle", 0.2}, {"outerConeAngle", 0.6}}},
       {"extras", {{"source_size", 0.05}, {"casts_shadows", false}}}},
      {{"type", "directional"}, {"intensity", 3}},
  };
  // Spot: parent moves to (0, 4, 0); the light node is rotated -90 deg about X, so its -Z
  // points down (-Y). Sun: unrotated, shining along -Z.
  const double s = std::sqrt(0.5);
  j["nodes"].push_back({{"name", "rig"}, {"translation", {0, 4, 0}}, {"children", {2}}});
  j["nodes"].push_back({{"name", "spot"},
                        {"rotation", {-s, 0, 0, s}},
                        {"extensions", {{"KHR_lights_punctual", {{"light", 0}}}}}});
  j["nodes"].push_back(
      {{"name", "sun"}, {"extensions", {{"KHR_lights_punctual", {{"light", 1}}}}}});
  j["scenes"][0]["nodes"] = {0, 1, 3};
  absl::StatusOr<ImportedScene> scene = Import(dir, j);
  ASSERT_TRUE(scene.ok()) << scene.status();
  ASSERT_EQ(scene->scene.lights.size(), 2u);
  const Light& spot = scene->scene.lights.at("rig/spot");
  EXPECT_EQ(spot.type, LightType::kSpot);
  EXPECT_FLOAT_EQ(spot.intensity, 40.0f);
  EXPECT_FLOAT_EQ(spot.range, 8.0f);
  EXPECT_FLOAT_EQ(spot.color.g, 0.5f);
  EXPECT_FLOAT_EQ(spot.inner_cone_angle, 0.2f);
  EXPECT_FLOAT_EQ(spot.outer_cone_angle, 0.6f);
  EXPECT_FLOAT_EQ(spot.source_size, 0.05f);
  EXPECT_FALSE(spot.casts_shadows);
  EXPECT_NEAR(spot.position.y, 4.0f, 1e-6f);
  EXPECT_NEAR(spot.direction.y, -1.0f, 1e-6f);
  const Light& sun = scene->scene.lights.at("sun");
  EXPECT_EQ(sun.type, LightType::kDirectional);
  EXPECT_NEAR(sun.source_size, 0.53 * M_PI / 180.0, 1e-7);
  EXPECT_NEAR(sun.direction.z, -1.0f, 1e-6f);
  EXPECT_FLOAT_EQ(sun.range, 0.0f);
}

TEST(GltfFeaturesTest, BadSpotConeNamesTheLight) {
  TempDir dir;
  nlohmann::json j = Triangle();
  j["extensions"]["KHR_lights_punctual"]["lights"] = {
      {{"name", "lamp"},
       {"type", "spot"},
       {"spot", {{"innerConeAngle", 0.7}, {"outerConeAngle", 0.6}}}}};
  j["nodes"][0]["extensions"]["KHR_lights_punctual"]["light"] = 0;
  absl::StatusOr<ImportedScene> s = Import(dir, j);
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(), HasSubstr("light 0 'lamp': spot cone angles"));
}

TEST(GltfFeaturesTest, NodeAndSceneExtras) {
  TempDir dir;
  nlohmann::json j = Triangle();
  j["nodes"][0]["extras"] = {{"lightmap_size", 64},
                             {"texel_density", 8.5},
                             {"casts_shadows", false},
                             {"receives_gi", false}};
  j["scenes"][0]["extras"] = {{"sky_radiance", {0.1, 0.2, 0.3}}};
  absl::StatusOr<ImportedScene> s = Import(dir, j);
  ASSERT_TRUE(s.ok()) << s.status();
  const Model& m = s->scene.models.at("tri");
  EXPECT_EQ(m.lightmap_size, 64);
  EXPECT_FLOAT_EQ(m.texel_density, 8.5f);
  EXPECT_FALSE(m.casts_shadows);
  EXPECT_FALSE(m.receives_gi);
  EXPECT_FLOAT_EQ(s->scene.environment.sky_radiance.z, 0.3f);

  j["nodes"][0]["extras"] = {{"lightmap_size", "big"}};
  s = Import(dir, j);
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(), HasSubstr("node 0 'tri' extras: 'lightmap_size'"));
}

TEST(GltfFeaturesTest, StripAndFanBecomeTriangleLists) {
  TempDir dir;
  // 4 vertices of a unit square as a strip (0,1,2,3) and as a fan.
  const float data[20] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0, 0, 0, 1, 0, 0, 1, 1, 1};
  const std::string bytes(reinterpret_cast<const char*>(data), sizeof(data));
  nlohmann::json j = Triangle();
  j["buffers"][0] = {{"uri", "data:application/octet-stream;base64," + absl::Base64Escape(bytes)},
                     {"byteLength", 80}};
  j["bufferViews"] = {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", 48}},
                      {{"buffer", 0}, {"byteOffset", 48}, {"byteLength", 32}}};
  j["accessors"][0]["count"] = 4;
  j["accessors"][1]["count"] = 4;
  auto prim = j["meshes"][0]["primitives"][0];
  prim["mode"] = 5;
  j["meshes"][0]["primitives"][0] = prim;
  prim["mode"] = 6;
  j["meshes"][0]["primitives"].push_back(prim);
  absl::StatusOr<ImportedScene> s = Import(dir, j);
  ASSERT_TRUE(s.ok()) << s.status();
  const MeshData& mesh = s->meshes.begin()->second;
  ASSERT_EQ(mesh.primitives.size(), 2u);
  // Strip (glTF spec): {0,1,2}, {1,3,2}; fan: {1,2,0}, {2,3,0}; the second primitive's vertices
  // follow the first's 4.
  EXPECT_EQ(mesh.indices, (std::vector<uint32_t>{0, 1, 2, 1, 3, 2, 5, 6, 4, 6, 7, 4}));
  EXPECT_EQ(mesh.primitives[1].first_index, 6u);
  EXPECT_EQ(mesh.primitives[1].index_count, 6u);
}

TEST(GltfFeaturesTest, DuplicatePathsAndMaterialNamesAreMadeUnique) {
  TempDir dir;
  nlohmann::json j = Triangle();
  j["nodes"] = {
      {{"name", "A"}, {"mesh", 0}}, {{"name", "A"}, {"mesh", 0}, {"children", {2}}}, {{"mesh", 0}}};
  j["scenes"][0]["nodes"] = {0, 1};
  j["materials"] = {
      {{"name", "paint"}},
      {{"name", "paint"},
       {"emissiveFactor", {1, 1, 0}},
       {"alphaMode", "MASK"},
       {"alphaCutoff", 0.3},
       {"extensions", {{"KHR_materials_emissive_strength", {{"emissiveStrength", 5}}}}}}};
  auto prim = j["meshes"][0]["primitives"][0];
  j["meshes"][0]["primitives"] = {prim, prim, prim};
  j["meshes"][0]["primitives"][0]["material"] = 0;
  j["meshes"][0]["primitives"][1]["material"] = 1;
  absl::StatusOr<ImportedScene> s = Import(dir, j);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->scene.models.count("A"), 1u);
  EXPECT_EQ(s->scene.models.count("A#2"), 1u);
  EXPECT_EQ(s->scene.models.count("A#2/node2"), 1u);
  EXPECT_EQ(s->scene.models.at("A").material_ids,
            (std::vector<std::string>{"paint", "paint#2", ""}));
  const Material& m = s->scene.materials.at("paint#2");
  EXPECT_FLOAT_EQ(m.emissive_strength, 5.0f);
  EXPECT_FLOAT_EQ(m.emissive_factor.y, 1.0f);
  EXPECT_EQ(m.alpha_mode, AlphaMode::kMask);
  EXPECT_FLOAT_EQ(m.alpha_cutoff, 0.3f);
  EXPECT_EQ(s->scene.materials.at("paint").alpha_mode, AlphaMode::kOpaque);
}

TEST(GltfFeaturesTest, NormalizedTexcoordsAndStridedViews) {
  TempDir dir;
  // Interleaved: per vertex 3 floats position + 2 uint16 normalized UVs + 2 bytes padding = 16.
  std::string bytes;
  const float pos[3][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  const uint16_t uv[3][2] = {{0, 0}, {65535, 0}, {0, 32768}};
  for (int v = 0; v < 3; ++v) {
    bytes.append(reinterpret_cast<const char*>(pos[v]), 12);
    bytes.append(reinterpret_cast<const char*>(uv[v]), 4);
  }
  nlohmann::json j = Triangle();
  j["buffers"][0] = {{"uri", "data:application/octet-stream;base64," + absl::Base64Escape(bytes)},
                     {"byteLength", 48}};
  j["bufferViews"] = {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", 48}, {"byteStride", 16}}};
  j["accessors"][1] = {{"bufferView", 0},    {"byteOffset", 12}, {"componentType", 5123},
                       {"normalized", true}, {"count", 3},       {"type", "VEC2"}};
  absl::StatusOr<ImportedScene> s = Import(dir, j);
  ASSERT_TRUE(s.ok()) << s.status();
  const MeshData& mesh = s->meshes.begin()->second;
  EXPECT_FLOAT_EQ(mesh.positions[2].y, 1.0f);
  EXPECT_FLOAT_EQ(mesh.uv1[1].x, 1.0f);
  EXPECT_NEAR(mesh.uv1[2].y, 32768.0f / 65535.0f, 1e-7f);
}

}  // namespace
}  // namespace cloudgi
