// Baker tests on Vulkan (lavapipe in CI): direct-light physics against analytic values,
// gutter, orientation, determinism and warnings. Lightmaps are kept small (32^2) for speed.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <glm/gtc/matrix_transform.hpp>

#include "absl/strings/str_cat.h"
#include "server/bake/bake.h"
#include "tests/bake/test_scenes.h"

namespace cloudgi {
namespace {

using testing::AddLight;
using testing::AddModel;
using ::testing::HasSubstr;
using testing::PointRadiance;
using testing::Quad;
using testing::QuadTexelCentre;
using testing::QuadTexelMean;

constexpr float kPi = 3.14159265358979f;
constexpr float kSide = 10.0f;  // metres
constexpr int kRes = 32;

BakeInput FloorScene(int resolution = kRes) {
  BakeInput in;
  AddModel(in, "floor", Quad(kSide));
  in.settings.resolution = resolution;
  return in;
}

Lightmap BakeOne(const BakeInput& in, std::vector<BakeWarning>* warnings = nullptr) {
  absl::StatusOr<BakeOutput> out = Bake(in, nullptr);
  EXPECT_TRUE(out.ok()) << out.status();
  if (!out.ok()) return {};
  EXPECT_EQ(out->lightmaps.size(), in.scene.models.size());
  if (warnings) *warnings = out->warnings;
  return out->lightmaps.at(0);
}

void ExpectNear1Percent(float got, float want, int x, int y) {
  EXPECT_NEAR(got, want, 0.01f * std::abs(want) + 1e-6f) << "texel " << x << "," << y;
}

TEST(DirectLightTest, PointLightInverseSquareCosine) {
  BakeInput in = FloorScene();
  Light& l = AddLight(in, "bulb", LightType::kPoint);
  l.intensity = 250.0f;
  l.position = {0.3f, 2.0f, -0.7f};
  const Lightmap lm = BakeOne(in);
  ASSERT_EQ(lm.width, kRes);
  for (int y = 0; y < kRes; ++y) {
    for (int x = 0; x < kRes; ++x) {
      const float want = PointRadiance(l, QuadTexelCentre(kSide, kRes, x, y), {0, 1, 0});
      const glm::vec3 got = lm.At(x, y);
      ExpectNear1Percent(got.r, want, x, y);
      EXPECT_EQ(got.r, got.g);
      EXPECT_EQ(got.r, got.b);
    }
  }
}

TEST(DirectLightTest, DirectionalLightLambert) {
  BakeInput in = FloorScene();
  Light& sun = AddLight(in, "sun", LightType::kDirectional);
  const float theta = 0.7f;
  sun.intensity = 1000.0f;
  sun.color = {1.0f, 0.5f, 0.25f};
  sun.direction = {std::sin(theta), -std::cos(theta), 0.0f};
  const Lightmap lm = BakeOne(in);
  const float want = 1000.0f * std::cos(theta) / kPi;
  for (int y = 0; y < kRes; ++y) {
    for (int x = 0; x < kRes; ++x) {
      const glm::vec3 got = lm.At(x, y);
      ExpectNear1Percent(got.r, want, x, y);
      ExpectNear1Percent(got.g, want * 0.5f, x, y);
      ExpectNear1Percent(got.b, want * 0.25f, x, y);
    }
  }
}

TEST(DirectLightTest, BackSideIsDark) {
  BakeInput in = FloorScene();
  AddLight(in, "below", LightType::kPoint).position = {0, -1, 0};
  const Lightmap lm = BakeOne(in);
  for (uint16_t t : lm.texels) EXPECT_EQ(t, 0);
}

TEST(DirectLightTest, SpotConeAndAxis) {
  BakeInput in = FloorScene();
  Light& l = AddLight(in, "spot", LightType::kSpot);
  l.intensity = 80.0f;
  l.position = QuadTexelCentre(kSide, kRes, 16, 16) + glm::vec3(0, 2, 0);  // over texel 16,16
  l.direction = {0, -1, 0};
  l.inner_cone_angle = 0.3f;
  l.outer_cone_angle = 0.6f;
  const Lightmap lm = BakeOne(in);
  ExpectNear1Percent(lm.At(16, 16).r, 80.0f / (kPi * 4.0f), 16, 16);
  EXPECT_EQ(lm.At(0, 0).r, 0.0f);  // ~60 degrees off axis, outside the 0.6 rad cone
  int outside = 0;
  for (int y = 0; y < kRes; ++y) {
    for (int x = 0; x < kRes; ++x) {
      const float want =
          QuadTexelMean(kSide, kRes, x, y, in.settings.supersample, [&](glm::vec3 p) {
            return PointRadiance(l, p, {0, 1, 0});
          });
      if (want == 0.0f) {
        EXPECT_EQ(lm.At(x, y).r, 0.0f) << x << "," << y;
        ++outside;
      } else {
        EXPECT_NEAR(lm.At(x, y).r, want, 0.01f * want + 1e-3f) << x << "," << y;  // falloff edge
      }
    }
  }
  EXPECT_GT(outside, 100);
}

TEST(DirectLightTest, RangeWindow) {
  BakeInput in = FloorScene();
  Light& l = AddLight(in, "lamp", LightType::kPoint);
  l.intensity = 50.0f;
  l.position = {0.0f, 1.0f, 0.0f};
  l.range = 3.0f;
  const Lightmap lm = BakeOne(in);
  int beyond = 0;
  for (int y = 0; y < kRes; ++y) {
    for (int x = 0; x < kRes; ++x) {
      const float want =
          QuadTexelMean(kSide, kRes, x, y, in.settings.supersample, [&](glm::vec3 p) {
            return PointRadiance(l, p, {0, 1, 0});
          });
      if (want == 0.0f) {  // every sample of the texel beyond the range
        EXPECT_EQ(lm.At(x, y).r, 0.0f) << x << "," << y;
        ++beyond;
      } else {
        EXPECT_NEAR(lm.At(x, y).r, want, 0.01f * want + 1e-4f) << x << "," << y;
      }
    }
  }
  EXPECT_GT(beyond, 500);
}

TEST(DirectLightTest, TransformedModelWithFaceNormals) {
  // A quad without normals turned to face +x (rotation about z), stretched and moved: face
  // normals and the inverse-transpose must still give the analytic value.
  BakeInput in;
  glm::mat4 world = glm::translate(glm::mat4(1.0f), glm::vec3(1, 2, 3));
  world = glm::rotate(world, -kPi / 2, glm::vec3(0, 0, 1));  // +y -> +x
  world = glm::scale(world, glm::vec3(2.0f, 1.0f, 0.5f));
  AddModel(in, "wall", Quad(4, 0.0f, 1.0f, /*normals=*/false), world);
  in.settings.resolution = kRes;
  Light& l = AddLight(in, "bulb", LightType::kPoint);
  l.intensity = 40.0f;
  l.position = {3.0f, 2.5f, 2.0f};
  const Lightmap lm = BakeOne(in);
  for (int y = 0; y < kRes; ++y) {
    for (int x = 0; x < kRes; ++x) {
      const glm::vec3 local = QuadTexelCentre(4, kRes, x, y);
      const glm::vec3 p = glm::vec3(world * glm::vec4(local, 1.0f));
      ExpectNear1Percent(lm.At(x, y).r, PointRadiance(l, p, {1, 0, 0}), x, y);
    }
  }
}

TEST(DirectLightTest, EmissionIsNotBakedAndAlbedoDoesNotScale) {
  BakeInput in = FloorScene();
  Material& m = in.scene.materials["glow"];
  m.id = "glow";
  m.base_color_factor = {0.2f, 0.3f, 0.4f, 1.0f};
  m.emissive_factor = {5.0f, 5.0f, 5.0f};
  in.scene.models["floor"].material_ids = {"glow"};
  Light& sun = AddLight(in, "sun", LightType::kDirectional);
  sun.direction = {0, -1, 0};
  sun.intensity = 10.0f;
  const Lightmap lm = BakeOne(in);
  for (int i = 0; i < kRes; ++i) ExpectNear1Percent(lm.At(i, i).g, 10.0f / kPi, i, i);
}

TEST(OrientationTest, CornerLightHitsMappedTexel) {
  // Asymmetric TEXCOORD_1: u follows world z and v follows world -x (transposed and flipped),
  // so a flipped U or V, or swapped axes, lights the wrong corner.
  BakeInput in;
  MeshData mesh = Quad(kSide);
  for (size_t i = 0; i < mesh.positions.size(); ++i) {
    const glm::vec3 p = mesh.positions[i];
    mesh.uv1[i] = {p.z / kSide + 0.5f, 0.5f - p.x / kSide};
  }
  AddModel(in, "floor", mesh);
  in.settings.resolution = kRes;
  Light& l = AddLight(in, "corner", LightType::kPoint);
  l.position = {4.5f, 0.3f, -4.0f};  // near the +x, -z corner
  l.intensity = 10.0f;
  const Lightmap lm = BakeOne(in);
  int best_x = 0, best_y = 0;
  for (int y = 0; y < kRes; ++y) {
    for (int x = 0; x < kRes; ++x) {
      if (lm.At(x, y).r > lm.At(best_x, best_y).r) best_x = x, best_y = y;
    }
  }
  const glm::vec2 uv(l.position.z / kSide + 0.5f, 0.5f - l.position.x / kSide);  // (0.1, 0.05)
  EXPECT_NEAR(best_x, static_cast<int>(uv.x * kRes), 1);
  EXPECT_NEAR(best_y, static_cast<int>(uv.y * kRes), 1);
  EXPECT_EQ(lm.At(kRes - 1 - best_x, kRes - 1 - best_y).r < lm.At(best_x, best_y).r * 0.1f, true);
}

TEST(GutterTest, UncoveredTexelsTakeANearbyCoveredValue) {
  BakeInput in;
  AddModel(in, "tile", Quad(kSide, 0.25f, 0.7f));
  in.settings.resolution = kRes;
  Light& l = AddLight(in, "bulb", LightType::kPoint);
  l.position = {1.0f, 1.5f, -2.0f};
  l.intensity = 30.0f;
  const Lightmap lm = BakeOne(in);
  // A texel is covered when any of its sample centres is on the island.
  const int f = in.settings.supersample;
  auto covered = [f](int x, int y) {
    return QuadTexelMean(1.0f, kRes, x, y, f, [](glm::vec3 p) {
             const float u = p.x + 0.5f, v = p.z + 0.5f;
             return u > 0.25f && u < 0.7f && v > 0.25f && v < 0.7f ? 1.0f : 0.0f;
           }) > 0.0f;
  };
  int uncovered = 0;
  for (int y = 0; y < kRes; ++y) {
    for (int x = 0; x < kRes; ++x) {
      EXPECT_GT(lm.At(x, y).r, 0.0f) << "black texel " << x << "," << y;
      if (covered(x, y)) continue;
      ++uncovered;
      // Next to the island, the value is one of its covered 4-neighbours' (distance 1).
      bool matched = false, adjacent = false;
      const int dx[] = {1, -1, 0, 0}, dy[] = {0, 0, 1, -1};
      for (int k = 0; k < 4; ++k) {
        const int nx = x + dx[k], ny = y + dy[k];
        if (nx < 0 || ny < 0 || nx >= kRes || ny >= kRes || !covered(nx, ny)) continue;
        adjacent = true;
        matched |= lm.At(nx, ny) == lm.At(x, y);
      }
      if (adjacent) {
        EXPECT_TRUE(matched) << "gutter texel " << x << "," << y;
      }
    }
  }
  EXPECT_GT(uncovered, 500);
}

TEST(DeterminismTest, TwoBakesAreBitIdentical) {
  BakeInput in = FloorScene();
  AddModel(in, "wall", Quad(3, 0.1f, 0.9f), glm::rotate(glm::mat4(1.0f), 1.0f, glm::vec3(1, 0, 0)));
  for (int i = 0; i < 5; ++i) {
    Light& l = AddLight(in, absl::StrCat("l", i), i % 2 ? LightType::kSpot : LightType::kPoint);
    l.position = {i - 2.0f, 1.0f + i * 0.3f, 0.5f * i};
    l.direction = {0.1f * i, -1.0f, 0.0f};
    l.intensity = 10.0f + i;
    l.range = i == 3 ? 4.0f : 0.0f;
  }
  in.settings.supersample = 2;
  const auto a = Bake(in, nullptr);
  const auto b = Bake(in, nullptr);
  ASSERT_TRUE(a.ok() && b.ok()) << a.status() << b.status();
  ASSERT_EQ(a->lightmaps.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(a->lightmaps[i].texels, b->lightmaps[i].texels);
    EXPECT_EQ(LightmapDigest(a->lightmaps[i]), LightmapDigest(b->lightmaps[i]));
  }
}

TEST(SupersampleTest, MatchesSingleSampleOnSmoothLight) {
  BakeInput in = FloorScene();
  Light& sun = AddLight(in, "sun", LightType::kDirectional);
  sun.direction = glm::normalize(glm::vec3(0.3f, -1.0f, 0.2f));
  sun.intensity = 100.0f;
  in.settings.supersample = 1;
  const Lightmap one = BakeOne(in);
  in.settings.supersample = 3;
  const Lightmap three = BakeOne(in);
  ASSERT_EQ(three.width, kRes);
  for (int i = 0; i < kRes; ++i) ExpectNear1Percent(three.At(i, 5).r, one.At(i, 5).r, i, 5);
}

TEST(BakeTest, ReportsProgressAndClampingAndBakesCleanUvs) {
  BakeInput in = FloorScene();
  // No overlap, and far enough from the hot light not to clamp: baked without a warning.
  AddModel(in, "clean", Quad(1), glm::translate(glm::mat4(1.0f), glm::vec3(20, 0, 0)));
  Light& l = AddLight(in, "hot", LightType::kPoint);
  l.position = {0, 0.01f, 0};
  l.intensity = 1e6f;  // 1e6 / (pi * 1e-4) near the light: beyond the half range
  std::vector<BakeProgress> events;
  const auto out = Bake(in, [&](const BakeProgress& p) { events.push_back(p); });
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->lightmaps[0].model_id, "clean");  // scene.models order (by id)
  EXPECT_EQ(out->texels, 2 * kRes * kRes);
  bool clamped = false;
  for (const BakeWarning& w : out->warnings) {
    EXPECT_NE(w.entity_id, "clean") << w.message;
    clamped |= w.entity_id == "floor" && w.message.find("clamped") != std::string::npos;
  }
  EXPECT_TRUE(clamped);
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.back().fraction, 1.0);
  for (size_t i = 1; i < events.size(); ++i) EXPECT_GE(events[i].fraction, events[i - 1].fraction);
}

}  // namespace
}  // namespace cloudgi
