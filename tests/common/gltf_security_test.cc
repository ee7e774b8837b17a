// Hostile and broken glTF files: confined external URIs, truncated and garbage input, bad
// accessor bounds, non-triangle modes, images that are not PNG/JPEG. Each gives a clear error.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "absl/strings/escaping.h"
#include "common/gltf_import.h"
#include "tests/common/gltf_test_util.h"

namespace cloudgi {
namespace {

using ::testing::HasSubstr;
using testing_util::MakeGlb;
using testing_util::TempDir;
using testing_util::TriangleBuffer;
using testing_util::TriangleGltf;
using testing_util::WriteFile;
namespace fs = std::filesystem;

std::string DataUri(const std::string& bytes) {
  return "data:application/octet-stream;base64," + absl::Base64Escape(bytes);
}

absl::StatusOr<ImportedScene> ImportJson(const TempDir& dir, const nlohmann::json& j,
                                         const std::string& name = "scene/scene.gltf") {
  WriteFile(dir.path() / name, j.dump());
  return ImportGltf((dir.path() / name).string());
}

TEST(GltfSecurityTest, ExternalBufferInsideTheFolderLoads) {
  TempDir dir;
  WriteFile(dir.path() / "scene/data/tri.bin", TriangleBuffer());
  absl::StatusOr<ImportedScene> s = ImportJson(dir, TriangleGltf({{"uri", "data/tri.bin"}}));
  ASSERT_TRUE(s.ok()) << s.status();
  const Model& m = s->scene.models.at("tri");
  EXPECT_EQ(m.name, "Tri");
  const MeshData& mesh = s->meshes.at(m.mesh.hash);
  ASSERT_EQ(mesh.uv1.size(), 3u);
  EXPECT_FLOAT_EQ(mesh.uv1[1].x, 0.9f);
}

TEST(GltfSecurityTest, ParentDirectoryUriIsRefusedEvenIfTheFileExists) {
  TempDir dir;
  WriteFile(dir.path() / "secret.bin", TriangleBuffer());
  absl::StatusOr<ImportedScene> s = ImportJson(dir, TriangleGltf({{"uri", "../secret.bin"}}));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.status().message(), HasSubstr("scene.gltf"));
  EXPECT_THAT(s.status().message(), HasSubstr("URI '../secret.bin' refused"));
  // Percent-encoded dots are decoded by tinygltf first, and still refused.
  s = ImportJson(dir, TriangleGltf({{"uri", "%2e%2e/secret.bin"}}));
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(), HasSubstr("refused"));
}

TEST(GltfSecurityTest, AbsoluteUriIsRefused) {
  TempDir dir;
  const std::string secret = (dir.path() / "secret.bin").string();
  WriteFile(secret, TriangleBuffer());
  absl::StatusOr<ImportedScene> s = ImportJson(dir, TriangleGltf({{"uri", secret}}));
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(), HasSubstr("URI '" + secret + "' refused"));
  EXPECT_THAT(s.status().message(), HasSubstr("absolute"));
}

TEST(GltfSecurityTest, SymlinkOutOfTheFolderIsRefused) {
  TempDir dir;
  WriteFile(dir.path() / "secret.bin", TriangleBuffer());
  fs::create_directories(dir.path() / "scene");
  fs::create_symlink(dir.path() / "secret.bin", dir.path() / "scene/link.bin");
  absl::StatusOr<ImportedScene> s = ImportJson(dir, TriangleGltf({{"uri", "link.bin"}}));
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(), HasSubstr("URI 'link.bin' refused"));
}

TEST(GltfSecurityTest, MissingBufferFileIsAnError) {
  TempDir dir;
  absl::StatusOr<ImportedScene> s = ImportJson(dir, TriangleGltf({{"uri", "nothere.bin"}}));
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(), HasSubstr("nothere.bin"));
}

TEST(GltfSecurityTest, GlbIsDetectedByMagicAndTruncationIsAnError) {
  TempDir dir;
  const std::string glb = MakeGlb(TriangleGltf(nlohmann::json::object()).dump(), TriangleBuffer());
  // A .glb named .gltf still loads: the magic bytes decide.
  WriteFile(dir.path() / "tri.gltf", glb);
  absl::StatusOr<ImportedScene> s = ImportGltf((dir.path() / "tri.gltf").string());
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->scene.models.count("tri"), 1u);
  for (size_t cut : {size_t{10}, size_t{30}, glb.size() / 2, glb.size() - 8}) {
    SCOPED_TRACE(cut);
    WriteFile(dir.path() / "cut.glb", glb.substr(0, cut));
    s = ImportGltf((dir.path() / "cut.glb").string());
    ASSERT_FALSE(s.ok());
    EXPECT_THAT(s.status().message(), HasSubstr("cut.glb"));
  }
}

TEST(GltfSecurityTest, GarbageAndEmptyFilesAreErrors) {
  TempDir dir;
  for (const std::string& bytes :
       {std::string("{\"asset\": {\"version\": \"2.0\""), std::string("\x01\x02garbage\xff", 11),
        std::string("[1,2]"), std::string("")}) {
    WriteFile(dir.path() / "bad.gltf", bytes);
    absl::StatusOr<ImportedScene> s = ImportGltf((dir.path() / "bad.gltf").string());
    ASSERT_FALSE(s.ok());
    EXPECT_THAT(s.status().message(), HasSubstr("bad.gltf"));
  }
  absl::StatusOr<ImportedScene> s = ImportGltf((dir.path() / "missing.gltf").string());
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), absl::StatusCode::kNotFound);
}

TEST(GltfSecurityTest, AccessorPastItsBufferViewNamesTheAccessor) {
  TempDir dir;
  nlohmann::json j = TriangleGltf({{"uri", DataUri(TriangleBuffer())}});
  j["accessors"][0]["count"] = 4;  // 48 bytes from a 36-byte view
  absl::StatusOr<ImportedScene> s = ImportJson(dir, j);
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(), HasSubstr("mesh 'Tri' primitive 0 POSITION: accessor 0"));
  EXPECT_THAT(s.status().message(), HasSubstr("bufferView 0 has 36"));
  // A view past the end of its buffer.
  j = TriangleGltf({{"uri", DataUri(TriangleBuffer())}});
  j["bufferViews"][1]["byteOffset"] = 40;
  s = ImportJson(dir, j);
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(), HasSubstr("exceeds buffer 0"));
  // An index past the vertices.
  j = TriangleGltf(
      {{"uri", DataUri(TriangleBuffer() + std::string("\x00\x00\x01\x00\x07\x00", 6))}});
  j["buffers"][0]["byteLength"] = 66;
  j["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", 60}, {"byteLength", 6}});
  j["accessors"].push_back(
      {{"bufferView", 2}, {"componentType", 5123}, {"count", 3}, {"type", "SCALAR"}});
  j["meshes"][0]["primitives"][0]["indices"] = 2;
  s = ImportJson(dir, j);
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(), HasSubstr("primitive 0: index 2 = 7 is out of range"));
}

TEST(GltfSecurityTest, LinesModeIsRefusedNamingThePrimitive) {
  TempDir dir;
  nlohmann::json j = TriangleGltf({{"uri", DataUri(TriangleBuffer())}});
  j["meshes"][0]["primitives"].push_back(j["meshes"][0]["primitives"][0]);
  j["meshes"][0]["primitives"].push_back(j["meshes"][0]["primitives"][0]);
  j["meshes"][0]["primitives"][2]["mode"] = 1;
  absl::StatusOr<ImportedScene> s = ImportJson(dir, j);
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(),
              HasSubstr("mesh 'Tri' primitive 2: mode LINES (1) is not a triangle mode"));
}

TEST(GltfSecurityTest, NonPngImageIsRefusedNamingTheImage) {
  TempDir dir;
  nlohmann::json j = TriangleGltf({{"uri", DataUri(TriangleBuffer())}});
  j["images"] = {
      {{"name", "gif"}, {"uri", "data:image/gif;base64," + absl::Base64Escape("GIF89a....")}}};
  j["textures"] = {{{"source", 0}}};
  j["materials"] = {{{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 0}}}}}}};
  j["meshes"][0]["primitives"][0]["material"] = 0;
  absl::StatusOr<ImportedScene> s = ImportJson(dir, j);
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(), HasSubstr("image 0 'gif': not a PNG or JPEG image"));
}

TEST(GltfSecurityTest, NodeCycleIsAnError) {
  TempDir dir;
  nlohmann::json j = TriangleGltf({{"uri", DataUri(TriangleBuffer())}});
  j["nodes"] = {{{"name", "a"}, {"children", {1}}}, {{"name", "b"}, {"children", {0}}}};
  absl::StatusOr<ImportedScene> s = ImportJson(dir, j);
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(), HasSubstr("reached twice"));
}

}  // namespace
}  // namespace cloudgi
