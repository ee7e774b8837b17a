// Import of the Khronos sample models in ../shared/scenes/khronos (not copied into the repo).
#include "common/gltf_import.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <glm/gtc/type_ptr.hpp>
#include <string>

#include "tests/common/gltf_test_util.h"

namespace cloudgi {
namespace {

using ::testing::HasSubstr;
using testing_util::Bounds;
using testing_util::WorldBounds;

std::string Khronos(const std::string& name) {
  return (std::filesystem::path(CLOUDGI_KHRONOS_DIR) / name).string();
}

class KhronosTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!std::filesystem::is_directory(CLOUDGI_KHRONOS_DIR)) {
      GTEST_SKIP() << "Khronos sample scenes not found at " << CLOUDGI_KHRONOS_DIR;
    }
  }
  static absl::StatusOr<ImportedScene> ImportNoUv(const std::string& name) {
    ImportOptions options;
    options.require_lightmap_uv = false;
    return ImportGltf(Khronos(name), options);
  }
};

void ExpectVec3Near(const glm::vec3& got, const glm::vec3& want, float tol = 1e-4f) {
  EXPECT_NEAR(got.x, want.x, tol);
  EXPECT_NEAR(got.y, want.y, tol);
  EXPECT_NEAR(got.z, want.z, tol);
}

// Triangle counts and world bounds computed independently (a Python decoder of the files' base64
// buffers applying the node transforms), not by this importer.
struct Expected {
  const char* file;
  size_t triangles;
  glm::vec3 lo, hi;
};

TEST_F(KhronosTest, TriangleCountsAndWorldBoundsMatchIndependentValues) {
  const Expected kFiles[] = {
      {"Box.gltf", 12, {-0.5f, -0.5f, -0.5f}, {0.5f, 0.5f, 0.5f}},
      {"BoxTextured.gltf", 12, {-0.5f, -0.5f, -0.5f}, {0.5f, 0.5f, 0.5f}},
      {"BoxVertexColors.gltf", 12, {0, 0, 0}, {1, 1, 1}},
      {"MultiUVTest.gltf", 12, {-1, -1, -1}, {1, 1, 1}},
      {"SimpleSparseAccessor.gltf", 12, {0, 0, 0}, {6, 4, 0}},
      {"TriangleWithoutIndices.gltf", 1, {0, 0, 0}, {1, 1, 0}},
      {"SimpleMeshes.gltf", 2, {0, 0, 0}, {2, 1, 0}},
      {"MultipleScenes.gltf", 2, {0, 0, 0}, {1, 1, 0}},
      {"Cameras.gltf", 2, {0, 0, -0.70759f}, {1, 0.70662f, 0}},
      {"TextureCoordinateTest.gltf", 10, {-1.2f, -1.2f, -0.05259f}, {1.2f, 1.2f, 0}},
  };
  for (const Expected& e : kFiles) {
    SCOPED_TRACE(e.file);
    absl::StatusOr<ImportedScene> s = ImportNoUv(e.file);
    ASSERT_TRUE(s.ok()) << s.status();
    size_t triangles = 0;
    Bounds b = WorldBounds(*s, &triangles);
    EXPECT_EQ(triangles, e.triangles);
    ExpectVec3Near(b.lo, e.lo, 2e-5f);
    ExpectVec3Near(b.hi, e.hi, 2e-5f);
  }
}

TEST_F(KhronosTest, FilesWithoutLightmapUvReportMeshPrimitiveAndTexcoord1) {
  absl::StatusOr<ImportedScene> s = ImportGltf(Khronos("Box.gltf"));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.status().message(), HasSubstr("Box.gltf"));
  EXPECT_THAT(s.status().message(), HasSubstr("mesh 'Mesh' primitive 0 has no TEXCOORD_1"));
  for (const char* f : {"SimpleMeshes.gltf", "TriangleWithoutIndices.gltf", "Cameras.gltf"}) {
    s = ImportGltf(Khronos(f));
    ASSERT_FALSE(s.ok()) << f;
    EXPECT_THAT(s.status().message(), HasSubstr("TEXCOORD_1")) << f;
  }
}

TEST_F(KhronosTest, BoxParentMatrixIsApplied) {
  absl::StatusOr<ImportedScene> s = ImportNoUv("Box.gltf");
  ASSERT_TRUE(s.ok()) << s.status();
  ASSERT_EQ(s->scene.models.size(), 1u);
  // Unnamed nodes: root node0 with child node1.
  const Model& m = s->scene.models.at("node0/node1");
  EXPECT_EQ(m.name, "Mesh");
  // The file's root matrix turns Z-up into Y-up: object +Z -> world +Y, object +Y -> world -Z.
  ExpectVec3Near(glm::vec3(m.world * glm::vec4(0, 0, 1, 1)), {0, 1, 0});
  ExpectVec3Near(glm::vec3(m.world * glm::vec4(0, 1, 0, 1)), {0, 0, -1});
  const MeshData& mesh = s->meshes.at(m.mesh.hash);
  EXPECT_EQ(mesh.normals.size(), mesh.positions.size());
  EXPECT_TRUE(mesh.uv1.empty());
  ASSERT_EQ(m.material_ids.size(), 1u);
  const Material& mat = s->scene.materials.at(m.material_ids[0]);
  EXPECT_EQ(mat.id, "material0");
  EXPECT_NEAR(mat.base_color_factor.r, 0.8f, 1e-6f);
  EXPECT_TRUE(mat.base_color_texture.empty());
}

TEST_F(KhronosTest, MultiUvTestLoadsWithEncodedTexturesAndCamera) {
  absl::StatusOr<ImportedScene> s = ImportGltf(Khronos("MultiUVTest.gltf"));
  ASSERT_TRUE(s.ok()) << s.status();
  ASSERT_EQ(s->scene.models.size(), 1u);
  const Model& m = s->scene.models.at("Cube");
  const MeshData& mesh = s->meshes.at(m.mesh.hash);
  EXPECT_EQ(mesh.uv1.size(), mesh.positions.size());
  EXPECT_EQ(mesh.uv0.size(), mesh.positions.size());
  const Material& mat = s->scene.materials.at("Material");
  EXPECT_EQ(mat.emissive_texcoord, 1);
  EXPECT_EQ(mat.base_color_texcoord, 0);
  EXPECT_FLOAT_EQ(mat.emissive_factor.g, 1.0f);
  for (const Digest& d : {mat.base_color_texture, mat.emissive_texture}) {
    ASSERT_FALSE(d.empty());
    const std::string& bytes = s->blobs.at(d.hash);
    EXPECT_EQ(bytes.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));  // kept encoded
    EXPECT_EQ(DigestOf(bytes), d);
  }
  // Camera: child "Correction_Camera" (rotation -90 deg about X) under "Camera" (TRS).
  ASSERT_EQ(s->cameras.size(), 1u);
  const ImportedCamera& cam = s->cameras[0];
  EXPECT_EQ(cam.node, "Camera/Correction_Camera");
  EXPECT_TRUE(cam.perspective);
  EXPECT_NEAR(cam.yfov, 0.50338f, 1e-5f);
  EXPECT_NEAR(cam.aspect, 1.77778f, 1e-5f);
  ExpectVec3Near(glm::vec3(cam.world[3]), {7.481132f, 5.343665f, 6.507640f});
  // Independently: parent q = (0.4835, 0.3369, -0.2087, 0.7805) times child rotation; the
  // camera's -Z looks from its position towards the cube at the origin (Blender's default view).
  const glm::vec3 view = glm::normalize(glm::mat3(cam.world) * glm::vec3(0, 0, -1));
  const glm::vec3 to_origin = glm::normalize(-glm::vec3(cam.world[3]));
  EXPECT_GT(glm::dot(view, to_origin), 0.99f);
}

TEST_F(KhronosTest, MeshPrimitiveModesNamesThePointsPrimitive) {
  absl::StatusOr<ImportedScene> s = ImportGltf(Khronos("MeshPrimitiveModes.gltf"));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.status().message(),
              HasSubstr("mesh 'mesh with POINTS' primitive 0: mode POINTS (0) is not a "
                        "triangle mode"));
}

TEST_F(KhronosTest, SparseAccessorSubstitutionsAreApplied) {
  absl::StatusOr<ImportedScene> s = ImportNoUv("SimpleSparseAccessor.gltf");
  ASSERT_TRUE(s.ok()) << s.status();
  const Model& m = s->scene.models.at("node0");
  const MeshData& mesh = s->meshes.at(m.mesh.hash);
  ASSERT_EQ(mesh.positions.size(), 14u);
  // From the file: sparse indices 8, 10, 12 get (1,2,0), (3,3,0), (5,4,0) over a base grid
  // whose y is 0 or 1.
  ExpectVec3Near(mesh.positions[8], {1, 2, 0});
  ExpectVec3Near(mesh.positions[10], {3, 3, 0});
  ExpectVec3Near(mesh.positions[12], {5, 4, 0});
  ExpectVec3Near(mesh.positions[9], {2, 1, 0});  // not substituted
  EXPECT_TRUE(mesh.normals.empty());
}

TEST_F(KhronosTest, TriangleWithoutIndicesGetsSequentialIndices) {
  absl::StatusOr<ImportedScene> s = ImportNoUv("TriangleWithoutIndices.gltf");
  ASSERT_TRUE(s.ok()) << s.status();
  const MeshData& mesh = s->meshes.at(s->scene.models.at("node0").mesh.hash);
  EXPECT_EQ(mesh.indices, (std::vector<uint32_t>{0, 1, 2}));
  ASSERT_EQ(mesh.primitives.size(), 1u);
  EXPECT_EQ(mesh.primitives[0].index_count, 3u);
}

TEST_F(KhronosTest, SimpleMeshesTwoModelsShareOneMeshBlob) {
  absl::StatusOr<ImportedScene> s = ImportNoUv("SimpleMeshes.gltf");
  ASSERT_TRUE(s.ok()) << s.status();
  ASSERT_EQ(s->scene.models.size(), 2u);
  const Model& a = s->scene.models.at("node0");
  const Model& b = s->scene.models.at("node1");
  EXPECT_EQ(a.mesh, b.mesh);
  EXPECT_EQ(s->blobs.size(), 1u);
  EXPECT_EQ(s->meshes.size(), 1u);
  EXPECT_EQ(DigestOf(s->blobs.at(a.mesh.hash)), a.mesh);
  ExpectVec3Near(glm::vec3(b.world[3]), {1, 0, 0});
  EXPECT_EQ(a.material_ids, std::vector<std::string>{""});  // default material
}

TEST_F(KhronosTest, MultipleScenesUsesDefaultSceneOne) {
  absl::StatusOr<ImportedScene> s = ImportNoUv("MultipleScenes.gltf");
  ASSERT_TRUE(s.ok()) << s.status();
  ASSERT_EQ(s->scene.models.size(), 1u);
  EXPECT_EQ(s->scene.models.count("node1"), 1u);  // scene 1 holds node 1, the square
}

TEST_F(KhronosTest, CamerasFindsBothCameras) {
  absl::StatusOr<ImportedScene> s = ImportNoUv("Cameras.gltf");
  ASSERT_TRUE(s.ok()) << s.status();
  ASSERT_EQ(s->cameras.size(), 2u);
  EXPECT_TRUE(s->cameras[0].perspective);
  EXPECT_NEAR(s->cameras[0].yfov, 0.7f, 1e-6f);
  EXPECT_FLOAT_EQ(s->cameras[0].zfar, 100.0f);
  EXPECT_FALSE(s->cameras[1].perspective);
  EXPECT_FLOAT_EQ(s->cameras[1].xmag, 1.0f);
  for (const ImportedCamera& c : s->cameras) ExpectVec3Near(glm::vec3(c.world[3]), {0.5f, 0.5f, 3});
  EXPECT_EQ(s->cameras[0].node, "node1");
  EXPECT_EQ(s->cameras[1].node, "node2");
}

TEST_F(KhronosTest, TexturedMaterialsShareOneTextureBlob) {
  absl::StatusOr<ImportedScene> s = ImportNoUv("TextureCoordinateTest.gltf");
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->scene.models.size(), 5u);
  EXPECT_EQ(s->scene.materials.size(), 5u);
  const Material& m = s->scene.materials.at("TopRightMat");
  EXPECT_TRUE(m.double_sided);
  ASSERT_FALSE(m.base_color_texture.empty());
  EXPECT_EQ(s->scene.materials.at("BottomLeftMat").base_color_texture, m.base_color_texture);
  EXPECT_TRUE(s->scene.materials.at("BackPlaneMat").base_color_texture.empty());
  EXPECT_EQ(s->scene.models.at("TopRightObj").material_ids,
            std::vector<std::string>{"TopRightMat"});
}

}  // namespace
}  // namespace cloudgi
