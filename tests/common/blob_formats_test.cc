#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <iterator>
#include <thread>

#include "common/digest.h"
#include "common/image_files.h"
#include "common/image_io.h"
#include "common/lightmap.h"
#include "common/mesh_blob.h"

namespace cloudgi {
namespace {

TEST(DigestTest, KnownSha256) {
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_TRUE(IsValidHash(Sha256Hex("")));
  EXPECT_FALSE(IsValidHash("ABC"));
}

MeshData Quad() {
  MeshData m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 0, 1}, {0, 0, 1}};
  m.normals.assign(4, {0, 1, 0});
  m.uv1 = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  m.indices = {0, 2, 1, 0, 3, 2};
  m.primitives = {{0, 6}};
  return m;
}

TEST(MeshBlobTest, RoundTrip) {
  const MeshData m = Quad();
  auto back = DecodeMesh(EncodeMesh(m));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->positions, m.positions);
  EXPECT_EQ(back->uv1, m.uv1);
  EXPECT_TRUE(back->uv0.empty());
  EXPECT_EQ(back->indices, m.indices);
  ASSERT_EQ(back->primitives.size(), 1u);
  EXPECT_EQ(back->primitives[0].index_count, 6u);
}

TEST(MeshBlobTest, RejectsTruncatedAndOutOfRange) {
  std::string bytes = EncodeMesh(Quad());
  EXPECT_FALSE(DecodeMesh(bytes.substr(0, bytes.size() - 1)).ok());
  MeshData bad = Quad();
  bad.indices[4] = 99;
  auto st = DecodeMesh(EncodeMesh(bad), "mesh 'Floor'");
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.status().message().find("mesh 'Floor'"), std::string::npos);
  EXPECT_NE(st.status().message().find("out of range"), std::string::npos);
}

TEST(LightmapTest, CanonicalRoundTripAndClamp) {
  Lightmap lm{"m", 2, 1, std::vector<uint16_t>(6)};
  lm.Set(0, 0, {1.0f, 0.5f, 1e9f});
  lm.Set(1, 0, {0.25f, 0.0f, 2.0f});
  EXPECT_FLOAT_EQ(lm.At(0, 0).z, kMaxHalf);
  auto back = DecodeLightmap(EncodeLightmap(lm), "m");
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->texels, lm.texels);
  EXPECT_EQ(LightmapDigest(*back), LightmapDigest(lm));
  EXPECT_EQ(LightmapDigest(lm).size, EncodedLightmapBytes(lm.width, lm.height));
  EXPECT_FALSE(DecodeLightmap("garbage", "m").ok());
}

}  // namespace
}  // namespace cloudgi

namespace cloudgi {
namespace {

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Determinism reaches the files: two writes of one lightmap, a second apart, are the same bytes
// (OIIO would otherwise stamp the time into the header), and the texels read back unchanged.
TEST(LightmapExrTest, WritesAreByteIdenticalAndRoundTrip) {
  Lightmap lm{"m", 3, 2, std::vector<uint16_t>(18)};
  for (int y = 0; y < 2; ++y) {
    for (int x = 0; x < 3; ++x) lm.Set(x, y, {0.1f * x, 0.2f * y, 1.5f});
  }
  const std::string dir = ::testing::TempDir();
  const std::string a = dir + "/exr_a.exr", b = dir + "/exr_b.exr";
  ASSERT_TRUE(WriteLightmapExr(lm, a).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));
  ASSERT_TRUE(WriteLightmapExr(lm, b).ok());
  EXPECT_EQ(ReadAll(a), ReadAll(b));
  auto back = ReadLightmapExr(a);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->width, 3);
  EXPECT_EQ(back->height, 2);
  EXPECT_EQ(back->texels, lm.texels);  // row 0 of the file is row 0 (v = 0) of the lightmap
}

}  // namespace
}  // namespace cloudgi
