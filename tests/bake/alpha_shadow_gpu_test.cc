// Alpha-tested and translucent shadows (issue 3): BLEND casters of alpha 0.25, 0.5 and 0.75
// transmit 0.75, 0.5 and 0.25 of the light (the 2x2 ordered pattern averaged by PCF and the
// down-sampling), under the sun and under a spot light; a MASK caster whose texture is
// transparent on its left half shadows only with its right half.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <glm/gtc/matrix_transform.hpp>
#include <map>
#include <string>
#include <vector>

#include "common/digest.h"
#include "common/lightmap.h"
#include "server/bake/bake.h"
#include "tests/bake/test_scenes.h"

namespace cloudgi {
namespace {

using testing::AddLight;
using testing::AddModel;
using testing::BakeAll;
using testing::PointRadiance;
using testing::Quad;
using testing::QuadTexelCentre;

constexpr float kSide = 8.0f;  // ground quad, metres
constexpr int kRes = 64;

// A caster quad (side 1.6 m, facing up) at height 1, centred on (x, 1, 0), with `material`.
void AddCaster(BakeInput& in, const std::string& id, float x, const Material& material) {
  MeshData quad = Quad(1.6f);
  quad.uv0 = quad.uv1;
  Model& m = AddModel(in, id, quad, glm::translate(glm::mat4(1.0f), glm::vec3(x, 1.0f, 0.0f)));
  in.scene.materials[material.id] = material;
  m.material_ids = {material.id};
}

Material Blend(const std::string& id, float alpha) {
  Material m;
  m.id = id;
  m.alpha_mode = AlphaMode::kBlend;
  m.base_color_factor = glm::vec4(0.8f, 0.8f, 0.8f, alpha);
  return m;
}

struct Transmission {
  float mean = 0, lo = 1e9f, hi = -1e9f;
  int texels = 0;
};

// Transmitted fraction (baked / unshadowed) over the ground texels at least `margin` metres
// inside the footprint of the caster centred on x (the light's shadow of it, `shift` metres
// along x for an oblique light).
Transmission Measure(const Lightmap& ground, float x, float margin,
                     const std::function<float(glm::vec3)>& unshadowed, float scale = 1.0f) {
  Transmission t;
  double sum = 0;
  const float half = 0.8f * scale - margin;
  for (int y = 0; y < kRes; ++y) {
    for (int i = 0; i < kRes; ++i) {
      const glm::vec3 p = QuadTexelCentre(kSide, kRes, i, y);
      if (std::abs(p.x - x * scale) > half || std::abs(p.z) > half) continue;
      const float f = ground.At(i, y).r / unshadowed(p);
      sum += f;
      t.lo = std::min(t.lo, f);
      t.hi = std::max(t.hi, f);
      ++t.texels;
    }
  }
  t.mean = t.texels > 0 ? static_cast<float>(sum / t.texels) : 0.0f;
  return t;
}

// The region's mean within 0.05 of 1 - alpha, and every texel within `texel_tolerance`.
// (Without block-aware taps single texels scattered by up to 0.16: the 2x2 pattern seen
// through a 0.75-texel PCF disk.)
void ExpectTransmissions(const BakeInput& in, const std::function<float(glm::vec3)>& unshadowed,
                         float scale, const char* light, float texel_tolerance) {
  const std::map<std::string, Lightmap> lm = BakeAll(in);
  ASSERT_EQ(lm.size(), 4u);
  const float alphas[3] = {0.25f, 0.5f, 0.75f};
  const float xs[3] = {-2.5f, 0.0f, 2.5f};
  for (int k = 0; k < 3; ++k) {
    const Transmission t = Measure(lm.at("ground"), xs[k], 0.2f, unshadowed, scale);
    fprintf(stderr, "%s: alpha %.2f transmits mean %.3f [%.3f, %.3f] over %d texels\n", light,
            alphas[k], t.mean, t.lo, t.hi, t.texels);
    EXPECT_GT(t.texels, 50);
    EXPECT_NEAR(t.mean, 1.0f - alphas[k], 0.05f) << light << " alpha " << alphas[k];
    EXPECT_NEAR(t.lo, 1.0f - alphas[k], texel_tolerance) << light << " alpha " << alphas[k];
    EXPECT_NEAR(t.hi, 1.0f - alphas[k], texel_tolerance) << light << " alpha " << alphas[k];
  }
}

BakeInput BlendScene() {
  BakeInput in;
  in.settings.resolution = kRes;
  in.settings.supersample = 2;
  AddModel(in, "ground", Quad(kSide));
  AddCaster(in, "quad_25", -2.5f, Blend("glass_25", 0.25f));
  AddCaster(in, "quad_50", 0.0f, Blend("glass_50", 0.5f));
  AddCaster(in, "quad_75", 2.5f, Blend("glass_75", 0.75f));
  return in;
}

TEST(AlphaShadowTest, BlendCastersTransmitOneMinusAlphaUnderTheSun) {
  BakeInput in = BlendScene();
  Light& sun = AddLight(in, "sun", LightType::kDirectional);
  sun.direction = {0, -1, 0};
  sun.intensity = 1000.0f;
  sun.source_size = 0.0093f;
  const float lit = sun.intensity / 3.14159265f;
  const auto unshadowed = [&](glm::vec3) { return lit; };
  ExpectTransmissions(in, unshadowed, 1.0f, "sun", 0.05f);
}

TEST(AlphaShadowTest, BlendCastersTransmitOneMinusAlphaUnderASpotLight) {
  BakeInput in = BlendScene();
  Light& spot = AddLight(in, "spot", LightType::kSpot);
  spot.position = {0, 6, 0};
  spot.direction = {0, -1, 0};
  spot.outer_cone_angle = 0.9f;
  spot.inner_cone_angle = 0.85f;
  spot.intensity = 1000.0f;
  spot.source_size = 0.02f;
  // From 6 m above, a caster at 1 m casts a shadow scaled by 6 / 5 about the point below.
  const auto unshadowed = [&](glm::vec3 p) { return PointRadiance(spot, p, {0, 1, 0}); };
  // PCF taps on a BLEND texel count its whole 2x2 pattern block: no dither noise per texel.
  ExpectTransmissions(in, unshadowed, 1.2f, "spot", 0.05f);
}

TEST(AlphaShadowTest, MaskCasterShadowsOnlyWhereItsTextureIsOpaque) {
  BakeInput in;
  in.settings.resolution = kRes;
  Image8 texture;
  texture.width = 8;
  texture.height = 2;
  for (int y = 0; y < texture.height; ++y) {
    for (int x = 0; x < texture.width; ++x) {
      const uint8_t a = x < texture.width / 2 ? 0 : 255;  // left half transparent
      texture.rgba.insert(texture.rgba.end(), {200, 200, 200, a});
    }
  }
  const Digest digest = DigestOf("mask texture, left half transparent");
  in.textures[digest.hash] = texture;
  Material leaf;
  leaf.id = "leaf";
  leaf.alpha_mode = AlphaMode::kMask;
  leaf.alpha_cutoff = 0.5f;
  leaf.base_color_texture = digest;
  leaf.base_color_texcoord = 0;
  AddModel(in, "ground", Quad(kSide));
  AddCaster(in, "leaf_quad", 0.0f, leaf);
  Light& sun = AddLight(in, "sun", LightType::kDirectional);
  sun.direction = {0, -1, 0};
  sun.intensity = 1000.0f;
  const float lit = sun.intensity / 3.14159265f;
  const Lightmap ground = BakeAll(in).at("ground");
  int left = 0, right = 0;
  for (int y = 0; y < kRes; ++y) {
    for (int i = 0; i < kRes; ++i) {
      const glm::vec3 p = QuadTexelCentre(kSide, kRes, i, y);
      if (std::abs(p.z) > 0.6f || std::abs(p.x) > 0.6f || std::abs(p.x) < 0.2f) continue;
      const float f = ground.At(i, y).r / lit;
      if (p.x < 0) {
        ++left;
        EXPECT_GE(f, 0.99f) << "texel " << i << "," << y << " under the transparent half";
      } else {
        ++right;
        EXPECT_LE(f, 0.01f) << "texel " << i << "," << y << " under the opaque half";
      }
    }
  }
  EXPECT_GT(left, 10);
  EXPECT_GT(right, 10);
}

}  // namespace
}  // namespace cloudgi
