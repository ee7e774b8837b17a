#include "client/preview.h"

#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>

namespace cloudgi {
namespace {

TEST(ToneMapTest, KnownValuesMapToKnownBytes) {
  // Reinhard 1/(1+1) = 0.5 -> sRGB 0.7354 -> 187.5 -> 188.
  EXPECT_EQ(ToneMapToByte(1.0f, 1.0f), 188);
  EXPECT_EQ(ToneMapToByte(2.0f, 0.5f), 188);
  EXPECT_EQ(ToneMapToByte(0.0f, 1.0f), 0);
  EXPECT_EQ(ToneMapToByte(-1.0f, 1.0f), 0);
  EXPECT_EQ(ToneMapToByte(1e30f, 1.0f), 255);
  EXPECT_EQ(ToneMapToByte(std::numeric_limits<float>::infinity(), 1.0f), 255);
  EXPECT_EQ(ToneMapToByte(std::numeric_limits<float>::quiet_NaN(), 1.0f), 0);
}

TEST(ToneMapTest, SrgbCurve) {
  EXPECT_FLOAT_EQ(LinearToSrgb(0.0f), 0.0f);
  EXPECT_FLOAT_EQ(LinearToSrgb(1.0f), 1.0f);
  EXPECT_NEAR(LinearToSrgb(0.0031308f), 0.04045f, 1e-5f);  // the two pieces meet
  EXPECT_NEAR(LinearToSrgb(0.18f), 0.4614f, 1e-4f);
}

TEST(ToneMapTest, ExposurePutsTheMeanAtAThirdOfWhite) {
  EXPECT_FLOAT_EQ(ExposureForMean(2.0f), 0.25f);
  EXPECT_FLOAT_EQ(ExposureForMean(0.0f), 1.0f);
  // The mean maps to 0.5/(1+0.5) = 1/3 linear -> sRGB 0.613 -> 156, whatever its scale.
  for (float mean : {0.01f, 1.0f, 300.0f}) {
    EXPECT_EQ(ToneMapToByte(mean, ExposureForMean(mean)), 156) << mean;
  }
}

Lightmap Uniform(int w, int h, glm::vec3 v) {
  Lightmap lm{"m", w, h, std::vector<uint16_t>(size_t{3} * w * h)};
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) lm.Set(x, y, v);
  }
  return lm;
}

TEST(SampleLightmapTest, BilinearBetweenTexelCentres) {
  Lightmap lm = Uniform(2, 1, glm::vec3(0.0f));
  lm.Set(1, 0, glm::vec3(4.0f, 2.0f, 1.0f));
  EXPECT_FLOAT_EQ(SampleLightmap(lm, {0.25f, 0.5f}).r, 0.0f);  // centre of texel 0
  EXPECT_FLOAT_EQ(SampleLightmap(lm, {0.75f, 0.5f}).r, 4.0f);  // centre of texel 1
  EXPECT_FLOAT_EQ(SampleLightmap(lm, {0.5f, 0.5f}).r, 2.0f);   // half way
  EXPECT_FLOAT_EQ(SampleLightmap(lm, {1.0f, 0.5f}).g, 2.0f);   // clamped to the edge
  EXPECT_FLOAT_EQ(SampleLightmap(lm, {-1.0f, 0.5f}).g, 0.0f);
}

TEST(MeanLuminanceTest, AveragesEveryTexel) {
  std::map<std::string, Lightmap> lms;
  lms["a"] = Uniform(2, 2, glm::vec3(1.0f));
  lms["b"] = Uniform(2, 2, glm::vec3(3.0f));
  EXPECT_NEAR(MeanLightmapLuminance(lms), 2.0f, 1e-3f);
  EXPECT_EQ(MeanLightmapLuminance({}), 0.0f);
}

// A 20 m square quad at z = 0 facing +Z, TEXCOORD_1 u along +x, v along -y (glTF: v down).
ImportedScene QuadScene() {
  ImportedScene s;
  MeshData mesh;
  mesh.positions = {{-10, -10, 0}, {10, -10, 0}, {10, 10, 0}, {-10, 10, 0}};
  mesh.uv1 = {{0, 1}, {1, 1}, {1, 0}, {0, 0}};
  mesh.indices = {0, 1, 2, 0, 2, 3};
  mesh.primitives = {{0, 6}};
  s.meshes["quadmesh"] = mesh;
  Model m;
  m.id = "Quad";
  m.mesh = Digest{"quadmesh", 1};
  m.material_ids = {""};
  s.scene.models["Quad"] = m;
  return s;
}

ImportedCamera CameraAt(glm::vec3 eye) {
  ImportedCamera cam;
  cam.world = glm::inverse(glm::lookAt(eye, glm::vec3(0.0f), glm::vec3(0, 1, 0)));
  cam.yfov = 0.8f;
  cam.znear = 0.1f;
  cam.zfar = 100.0f;
  return cam;
}

TEST(RenderPreviewTest, UniformLightmapOnWhiteGivesTheMeanGrey) {
  ImportedScene s = QuadScene();
  s.cameras.push_back(CameraAt({0, 0, 2}));
  std::map<std::string, Lightmap> lms;
  lms["Quad"] = Uniform(4, 4, glm::vec3(7.0f));
  absl::StatusOr<PreviewImage> img = RenderPreview(s, lms, {64, 48});
  ASSERT_TRUE(img.ok()) << img.status();
  ASSERT_EQ(img->width, 64);
  ASSERT_EQ(img->height, 48);
  for (uint8_t v : img->rgb) ASSERT_EQ(v, 156);  // the quad fills the view
}

TEST(RenderPreviewTest, LightmapIsNotFlipped) {
  // Texel row 0 (v = 0, the top of the quad: +y) is lit, row 1 dark.
  ImportedScene s = QuadScene();
  s.cameras.push_back(CameraAt({0, 0, 2}));
  Lightmap lm = Uniform(1, 2, glm::vec3(0.0f));
  lm.Set(0, 0, glm::vec3(1.0f));
  std::map<std::string, Lightmap> lms{{"Quad", lm}};
  absl::StatusOr<PreviewImage> img = RenderPreview(s, lms, {64, 48});
  ASSERT_TRUE(img.ok()) << img.status();
  const auto at = [&](int x, int y) { return img->rgb[(static_cast<size_t>(y) * 64 + x) * 3]; };
  EXPECT_GT(at(32, 2), at(32, 45));  // image top brighter than the bottom
}

TEST(RenderPreviewTest, DefaultViewFramesTheScene) {
  ImportedScene s = QuadScene();
  s.scene.environment.sky_radiance = glm::vec3(0.0f);
  std::map<std::string, Lightmap> lms{{"Quad", Uniform(2, 2, glm::vec3(1.0f))}};
  absl::StatusOr<PreviewImage> img = RenderPreview(s, lms, {64, 48});
  ASSERT_TRUE(img.ok()) << img.status();
  const size_t centre = (size_t{24} * 64 + 32) * 3;
  EXPECT_EQ(img->rgb[centre], 156);  // the quad is in the middle
  EXPECT_EQ(img->rgb[0], 0);         // the corner sees the black sky
}

TEST(RenderPreviewTest, EmissionAndAlbedoShade) {
  ImportedScene s = QuadScene();
  s.cameras.push_back(CameraAt({0, 0, 2}));
  Material red;
  red.id = "red";
  red.base_color_factor = {1, 0, 0, 1};
  red.emissive_factor = {0, 0, 1};
  red.emissive_strength = 2.0f;
  s.scene.materials["red"] = red;
  s.scene.models["Quad"].material_ids = {"red"};
  std::map<std::string, Lightmap> lms{{"Quad", Uniform(2, 2, glm::vec3(2.0f))}};
  absl::StatusOr<PreviewImage> img = RenderPreview(s, lms, {16, 16});
  ASSERT_TRUE(img.ok()) << img.status();
  // Exposure 0.25 (mean 2): red = albedo 1 x lightmap 2 x 0.25 = 0.5 -> Reinhard 1/3 -> 156;
  // green 0; blue = emission 2*0.25 = 0.5 -> 156.
  EXPECT_EQ(img->rgb[0], 156);
  EXPECT_EQ(img->rgb[1], 0);
  EXPECT_EQ(img->rgb[2], 156);
}

TEST(RenderPreviewTest, UnknownMaterialIsAnError) {
  ImportedScene s = QuadScene();
  s.scene.models["Quad"].material_ids = {"nope"};
  absl::StatusOr<PreviewImage> img = RenderPreview(s, {}, {16, 16});
  ASSERT_FALSE(img.ok());
  EXPECT_NE(img.status().message().find("nope"), absl::string_view::npos);
}

}  // namespace
}  // namespace cloudgi
