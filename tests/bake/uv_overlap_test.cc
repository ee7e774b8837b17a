// Overlapping TEXCOORD_1 islands are refused (issue 2) before any GPU work, so these tests run
// without Vulkan: the detector itself, the refusal message, and MultiUVTest.gltf.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "absl/strings/str_cat.h"
#include "common/gltf_import.h"
#include "common/image_io.h"
#include "server/bake/bake.h"
#include "server/bake/uv_analysis.h"
#include "tests/bake/test_scenes.h"

namespace cloudgi {
namespace {

using testing::AddModel;
using ::testing::HasSubstr;
using ::testing::Not;
using testing::Quad;

// Quad(1) over [0, 0.5]^2 plus a second quad over [0.25, 0.75]^2: they share [0.25, 0.5]^2.
MeshData TwoOverlappingQuads() {
  MeshData mesh = Quad(1, 0.0f, 0.5f);
  const MeshData second = Quad(1, 0.25f, 0.75f);
  for (uint32_t i : second.indices) mesh.indices.push_back(i + 4);
  mesh.positions.insert(mesh.positions.end(), second.positions.begin(), second.positions.end());
  mesh.normals.insert(mesh.normals.end(), second.normals.begin(), second.normals.end());
  mesh.uv1.insert(mesh.uv1.end(), second.uv1.begin(), second.uv1.end());
  mesh.primitives = {{0, 12}};
  return mesh;
}

TEST(UvOverlapTest, SharedDiagonalIsNotAnOverlap) {
  EXPECT_EQ(FindUvOverlap(Quad(1), 64).texels, 0);
}

TEST(UvOverlapTest, CountsOverlappingTexelsAndNamesAPair) {
  const UvOverlap overlap = FindUvOverlap(TwoOverlappingQuads(), 64);
  EXPECT_EQ(overlap.texels, 16 * 16);  // texel centres in [0.25, 0.5]^2 of a 64^2 map
  EXPECT_LT(overlap.first_triangle, 2u);
  EXPECT_GE(overlap.second_triangle, 2u);
  Model m;
  m.id = "box";
  m.name = "BoxMesh";
  EXPECT_THAT(OverlapMessage(m, overlap),
              HasSubstr("model 'box' mesh 'BoxMesh': 256 texels covered by overlapping"));
  EXPECT_EQ(OverlapMessage(m, UvOverlap{}), "");
}

TEST(UvOverlapTest, BakeRefusesEveryOverlappingModel) {
  BakeInput in;
  in.settings.resolution = 64;
  AddModel(in, "clean", Quad(1));
  AddModel(in, "first", TwoOverlappingQuads());
  MeshData twice = Quad(2);  // a different mesh whose two copies cover the same texels
  for (size_t i = 0, n = twice.indices.size(); i < n; ++i)
    twice.indices.push_back(twice.indices[i]);
  twice.primitives = {{0, 12}};
  AddModel(in, "second", twice);
  const absl::StatusOr<BakeOutput> out = Bake(in, nullptr);
  ASSERT_FALSE(out.ok());
  EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument);
  const std::string message(out.status().message());
  EXPECT_THAT(message, HasSubstr("overlap"));
  EXPECT_THAT(message, HasSubstr("model 'first' mesh 'first_mesh': 256 texels"));
  EXPECT_THAT(message, HasSubstr("model 'second' mesh 'second_mesh': 4096 texels"));
  EXPECT_THAT(message, HasSubstr("(e.g. triangles "));
  EXPECT_THAT(message, Not(HasSubstr("'clean'")));
}

// Builds a BakeInput the way the service does: meshes decoded, textures decoded from blobs.
BakeInput FromImport(const ImportedScene& imported) {
  BakeInput in;
  in.scene = imported.scene;
  in.meshes = imported.meshes;
  for (const auto& [id, material] : imported.scene.materials) {
    for (const Digest* d : {&material.base_color_texture, &material.emissive_texture}) {
      if (d->empty() || in.textures.count(d->hash)) continue;
      absl::StatusOr<Image8> image = DecodeTexture(imported.blobs.at(d->hash), d->hash);
      EXPECT_TRUE(image.ok()) << image.status();
      if (image.ok()) in.textures[d->hash] = *std::move(image);
    }
  }
  return in;
}

TEST(UvOverlapTest, MultiUvTestIsRefusedNamingTheMesh) {
  const std::string path = std::string(CLOUDGI_KHRONOS_DIR) + "/MultiUVTest.gltf";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "not found: " << path;
  const absl::StatusOr<ImportedScene> imported = ImportGltf(path);
  ASSERT_TRUE(imported.ok()) << imported.status();
  ASSERT_FALSE(imported->scene.models.empty());
  const BakeInput in = FromImport(*imported);
  const absl::StatusOr<BakeOutput> out = Bake(in, nullptr);
  ASSERT_FALSE(out.ok());
  EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument) << out.status();
  const Model& model = in.scene.models.begin()->second;
  EXPECT_THAT(std::string(out.status().message()), HasSubstr("overlap"));
  EXPECT_THAT(std::string(out.status().message()),
              HasSubstr(absl::StrCat("mesh '", model.name, "'")));
}

}  // namespace
}  // namespace cloudgi
