// Super-sampling (issue 3): thin geometry gets its light after the down-sample, and baking a
// model's raster in chunks gives the same lightmap as one piece.
#include <gtest/gtest.h>

#include <cmath>
#include <glm/glm.hpp>

#include "absl/strings/str_cat.h"
#include "server/bake/bake.h"
#include "server/bake/indirect.h"
#include "tests/bake/test_scenes.h"

namespace cloudgi {
namespace {

using testing::AddLight;
using testing::AddModel;
using testing::BakeAll;
using testing::Quad;

constexpr float kPi = 3.14159265358979f;
constexpr int kRes = 64;

// A square pole 4 cm wide and 2 m tall on the y axis, one primitive, its four side faces
// (+x, -x, +z, -z) each a UV island 0.8 texels wide that straddles a texel border, so no texel
// centre lies on any face: at one sample per texel the pole has no covered texel at all.
struct Pole {
  static constexpr float kHalf = 0.02f, kHeight = 2.0f;
  static constexpr float kV0 = 0.1f, kV1 = 0.9f;
  static float U0(int face) { return (8.0f + 16.0f * face + 0.6f) / kRes; }
  static float U1(int face) { return U0(face) + 0.8f / kRes; }
  static glm::vec3 Normal(int face) {
    const glm::vec3 n[4] = {{1, 0, 0}, {-1, 0, 0}, {0, 0, 1}, {0, 0, -1}};
    return n[face];
  }
  static MeshData Mesh() {
    MeshData m;
    for (int f = 0; f < 4; ++f) {
      const glm::vec3 n = Normal(f);
      const glm::vec3 t = glm::cross(glm::vec3(0, 1, 0), n);  // across the face
      const uint32_t base = static_cast<uint32_t>(m.positions.size());
      for (const auto& [s, y] :
           {std::pair{-1.0f, 0.0f}, {1.0f, 0.0f}, {1.0f, 1.0f}, {-1.0f, 1.0f}}) {
        m.positions.push_back(n * kHalf + t * (s * kHalf) + glm::vec3(0, y * kHeight, 0));
        m.normals.push_back(n);
        m.uv1.push_back({s < 0 ? U0(f) : U1(f), y > 0 ? kV0 : kV1});
      }
      for (uint32_t i : {0u, 1u, 2u, 0u, 2u, 3u}) m.indices.push_back(base + i);
    }
    m.primitives = {{0, static_cast<uint32_t>(m.indices.size())}};
    return m;
  }
};

// Max |lit / analytic - 1| over the texels of every face's strip (rows well inside the island),
// for the pole lit from the side by a shadowed sun. Back faces must stay dark.
float WorstPoleError(int supersample) {
  BakeInput in;
  in.settings.resolution = kRes;
  in.settings.supersample = supersample;
  AddModel(in, "pole", Pole::Mesh());
  Light& sun = AddLight(in, "sun", LightType::kDirectional);
  sun.direction = glm::normalize(glm::vec3(-1.0f, -0.4f, -0.55f));
  sun.intensity = 1000.0f;
  const Lightmap lm = BakeAll(in).at("pole");
  float worst = 0;
  for (int f = 0; f < 4; ++f) {
    const float want =
        sun.intensity * std::max(0.0f, glm::dot(Pole::Normal(f), -sun.direction)) / kPi;
    const int x0 = static_cast<int>(std::floor(Pole::U0(f) * kRes));
    for (int x = x0; x <= x0 + 1; ++x) {
      for (int y = static_cast<int>(Pole::kV0 * kRes) + 2; y < Pole::kV1 * kRes - 2; ++y) {
        const float got = lm.At(x, y).r;
        if (want > 0) {
          worst = std::max(worst, std::abs(got / want - 1.0f));
        } else {
          EXPECT_LE(got, 1e-3f) << "back face " << f << " texel " << x << "," << y;
        }
      }
    }
  }
  return worst;
}

TEST(SupersampleTest, ThinPoleTexelsGetTheAnalyticLight) {
  const float worst = WorstPoleError(BakeSettings::kDefaultSupersample);
  fprintf(stderr, "pole: worst relative error %.4f at %dx%d samples per texel\n", worst,
          BakeSettings::kDefaultSupersample, BakeSettings::kDefaultSupersample);
  EXPECT_LE(worst, 0.05f);
  // The same pole at one sample per texel has no covered texel: the test can tell.
  EXPECT_GT(WorstPoleError(1), 0.5f);
}

// A shadowed point light, a sun and one bounce on a floor with a lid over it: chunks of 96
// samples (24 texels at 4x4, the last ones partial) against one chunk for the floor's whole
// 240^2 raster (60 texels at 10 texels/m).
// A 6 m floor (60 texels a side at 10 texels/m) under a 1 m lid, lit by a bulb, 1 bounce.
BakeInput FloorUnderALid(int supersample) {
  BakeInput in;
  in.settings.texel_density = 10.0f;
  in.settings.supersample = supersample;
  in.settings.bounces = 1;
  AddModel(in, "floor", Quad(6.0f));
  AddModel(in, "lid", Quad(1.0f), glm::translate(glm::mat4(1.0f), glm::vec3(0.4f, 1.0f, -0.3f)));
  Light& bulb = AddLight(in, "bulb", LightType::kPoint);
  bulb.position = {0.0f, 2.5f, 0.0f};
  bulb.intensity = 60.0f;
  bulb.source_size = 0.1f;
  return in;
}

TEST(SupersampleTest, ChunkedRasterMatchesOneChunk) {
  BakeInput in = FloorUnderALid(4);
  Light& sun = AddLight(in, "sun", LightType::kDirectional);
  sun.direction = glm::normalize(glm::vec3(0.4f, -1.0f, 0.3f));
  sun.intensity = 300.0f;
  sun.source_size = 0.02f;
  const auto whole = BakeAll(in);
  ASSERT_EQ(whole.at("floor").width, 60);
  in.settings.chunk_samples = 96;
  const auto chunked = BakeAll(in);
  ASSERT_EQ(whole.size(), chunked.size());
  for (const auto& [id, lm] : whole) {
    const Lightmap& other = chunked.at(id);
    double diff = 0, sum = 0;
    for (int y = 0; y < lm.height; ++y) {
      for (int x = 0; x < lm.width; ++x) {
        const glm::vec3 a = lm.At(x, y), b = other.At(x, y);
        diff += std::abs(a.r - b.r) + std::abs(a.g - b.g) + std::abs(a.b - b.b);
        sum += a.r + a.g + a.b;
      }
    }
    EXPECT_LE(diff, 1e-3 * sum) << id;
    EXPECT_GT(sum, 0) << id;
  }
}

// The indirect light is added from the G-buffer read back a band of texel rows at a time: a band
// of one texel row and one band for the whole raster give the same bits.
TEST(SupersampleTest, IndirectLightBandsGiveTheSameBits) {
  BakeInput in = FloorUnderALid(2);
  in.scene.environment.sky_radiance = glm::vec3(300.0f);  // indirect light on every texel
  const auto usual = BakeAll(in);                         // 60 texel rows: two bands
  ASSERT_EQ(usual.at("floor").height, 60);
  for (const uint32_t rows : {1u, 1000u}) {
    IndirectLight::SetBandTexelRowsForTesting(rows);
    const auto banded = BakeAll(in);
    IndirectLight::SetBandTexelRowsForTesting(0);
    ASSERT_EQ(banded.size(), usual.size());
    for (const auto& [id, lm] : usual) {
      EXPECT_TRUE(banded.at(id).texels == lm.texels) << id << ", bands of " << rows;
    }
  }
}

}  // namespace
}  // namespace cloudgi
