// The bundled example scene imports as intended: 7 models with usable lightmap UVs, one light,
// normals into the room.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "common/gltf_import.h"

namespace cloudgi {
namespace {

const std::string kCornellBox =
    (std::filesystem::path(CLOUDGI_EXAMPLES_DIR) / "cornell_box" / "cornell_box.gltf").string();

float Cross2(glm::vec2 a, glm::vec2 b) { return a.x * b.y - a.y * b.x; }

// Counts, over a `res` x `res` grid of texel centres, how many triangles cover each one;
// returns the number of texels covered more than once (overlapping UV islands).
int OverlappingTexels(const MeshData& mesh, int res) {
  std::vector<int> hits(res * res, 0);
  for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    const glm::vec2 a = mesh.uv1[mesh.indices[t]], b = mesh.uv1[mesh.indices[t + 1]],
                    c = mesh.uv1[mesh.indices[t + 2]];
    const float area = Cross2(b - a, c - a);
    if (area == 0.0f) continue;
    for (int y = 0; y < res; ++y) {
      for (int x = 0; x < res; ++x) {
        const glm::vec2 p((x + 0.5f) / res, (y + 0.5f) / res);
        // Strictly inside (either winding): texel centres on an edge shared by two triangles of
        // one island are not overlaps; a real overlap always covers interior points.
        const float w0 = Cross2(b - a, p - a) / area, w1 = Cross2(c - b, p - b) / area,
                    w2 = Cross2(a - c, p - c) / area;
        if (w0 > 1e-5f && w1 > 1e-5f && w2 > 1e-5f) ++hits[y * res + x];
      }
    }
  }
  int overlapping = 0;
  for (int h : hits) overlapping += h > 1;
  return overlapping;
}

TEST(CornellBoxTest, ImportsWithSevenModelsOneLightAndValidLightmapUvs) {
  absl::StatusOr<ImportedScene> s = ImportGltf(kCornellBox);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->scene.models.size(), 7u);
  ASSERT_EQ(s->scene.lights.size(), 1u);
  EXPECT_EQ(s->cameras.size(), 1u);
  const Light& light = s->scene.lights.begin()->second;
  EXPECT_EQ(light.type, LightType::kPoint);
  EXPECT_GT(light.intensity, 0.0f);
  EXPECT_GT(light.range, 3.5f);  // reaches every corner of the 2 m box
  EXPECT_GT(light.position.y, 1.5f);
  EXPECT_LT(light.position.y, 2.0f);  // just under the ceiling
  for (const auto& [id, model] : s->scene.models) {
    SCOPED_TRACE(id);
    const MeshData& mesh = s->meshes.at(model.mesh.hash);
    ASSERT_EQ(mesh.uv1.size(), mesh.positions.size());
    for (const glm::vec2& uv : mesh.uv1) {
      EXPECT_GE(uv.x, 0.0f);
      EXPECT_LE(uv.x, 1.0f);
      EXPECT_GE(uv.y, 0.0f);
      EXPECT_LE(uv.y, 1.0f);
    }
    EXPECT_EQ(OverlappingTexels(mesh, 128), 0);
    EXPECT_GT(model.lightmap_size, 0);
  }
}

TEST(CornellBoxTest, WallNormalsFaceTheRoomAndBoxNormalsFaceOut) {
  absl::StatusOr<ImportedScene> s = ImportGltf(kCornellBox);
  ASSERT_TRUE(s.ok()) << s.status();
  const glm::vec3 room_centre(0.0f, 1.0f, 0.0f);
  for (const auto& [id, model] : s->scene.models) {
    SCOPED_TRACE(id);
    const MeshData& mesh = s->meshes.at(model.mesh.hash);
    ASSERT_EQ(mesh.normals.size(), mesh.positions.size());
    const bool is_box = id.find("box") != std::string::npos;
    const glm::vec3 box_centre(model.world[3]);
    for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
      const glm::vec3 p[3] = {
          glm::vec3(model.world * glm::vec4(mesh.positions[mesh.indices[t]], 1)),
          glm::vec3(model.world * glm::vec4(mesh.positions[mesh.indices[t + 1]], 1)),
          glm::vec3(model.world * glm::vec4(mesh.positions[mesh.indices[t + 2]], 1))};
      // The winding agrees with the stored normal, and both point the right way.
      const glm::vec3 face = glm::normalize(glm::cross(p[1] - p[0], p[2] - p[0]));
      const glm::vec3 n = glm::normalize(glm::mat3(model.world) * mesh.normals[mesh.indices[t]]);
      EXPECT_GT(glm::dot(face, n), 0.999f);
      const glm::vec3 centroid = (p[0] + p[1] + p[2]) / 3.0f;
      const glm::vec3 towards = is_box ? centroid - box_centre : room_centre - centroid;
      EXPECT_GT(glm::dot(n, towards), 0.0f);
      // Everything lies inside the 2 m room.
      for (const glm::vec3& q : p) {
        EXPECT_LE(glm::abs(q.x), 1.0f + 1e-5f);
        EXPECT_LE(glm::abs(q.z), 1.0f + 1e-5f);
        EXPECT_GE(q.y, -1e-5f);
        EXPECT_LE(q.y, 2.0f + 1e-5f);
      }
    }
  }
}

// The overlap counter itself finds overlaps: MultiUVTest's six TEXCOORD_1 islands overlap.
TEST(CornellBoxTest, OverlapCounterFindsMultiUvTestOverlaps) {
  const std::string path = std::string(CLOUDGI_KHRONOS_DIR) + "/MultiUVTest.gltf";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "not found: " << path;
  absl::StatusOr<ImportedScene> s = ImportGltf(path);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_GT(OverlappingTexels(s->meshes.begin()->second, 128), 100);
}

}  // namespace
}  // namespace cloudgi
