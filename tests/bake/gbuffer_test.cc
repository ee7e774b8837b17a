// The G-buffer pass on its own: coverage, world position and normal at texel centres, sRGB
// texture decoding and emission (factor x texture x strength).
#include <gtest/gtest.h>

#include <cmath>

#include "common/check.h"
#include "server/bake/gbuffer_pass.h"
#include "server/gpu/commands.h"
#include "tests/bake/test_scenes.h"

namespace cloudgi {
namespace {

using testing::Quad;
using testing::QuadTexelCentre;

float SrgbToLinear(uint8_t v) {
  const float c = v / 255.0f;
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

std::vector<glm::vec4> Read(const gpu::Context& ctx, const gpu::Image& image) {
  std::vector<glm::vec4> texels(image.width() * image.height());
  CHECK_OK(gpu::DownloadImage(ctx, image, VK_IMAGE_LAYOUT_GENERAL,
                              VK_PIPELINE_STAGE_2_COMPUTE_SHADER_BIT, texels.data(),
                              texels.size() * sizeof(glm::vec4)));
  return texels;
}

TEST(GBufferTest, AttributesAtTexelCentres) {
  absl::StatusOr<gpu::Context> ctx = gpu::Context::Create();
  ASSERT_TRUE(ctx.ok()) << ctx.status();
  absl::StatusOr<GBufferPass> pass = GBufferPass::Create(*ctx);
  ASSERT_TRUE(pass.ok()) << pass.status();
  absl::StatusOr<TextureCache> cache = TextureCache::Create(*ctx);
  ASSERT_TRUE(cache.ok()) << cache.status();

  constexpr int kRes = 8;
  constexpr float kSide = 2.0f;
  MeshData mesh = Quad(kSide, 0.25f, 0.75f);  // island in the middle: a ring stays uncovered
  mesh.uv0 = mesh.uv1;
  const std::map<std::string, Image8> textures = {{"base", Image8{1, 1, {128, 64, 255, 200}}},
                                                  {"glow", Image8{1, 1, {255, 188, 0, 255}}}};
  Material m;
  m.id = "m";
  m.base_color_factor = {0.5f, 1.0f, 1.0f, 1.0f};
  m.base_color_texture.hash = "base";
  m.emissive_factor = {1.0f, 2.0f, 3.0f};
  m.emissive_texture.hash = "glow";
  m.emissive_texcoord = 1;
  m.emissive_strength = 4.0f;
  Model model;
  model.id = "tile";

  absl::StatusOr<GBuffer> g = GBuffer::Create(*ctx, kRes, kRes);
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_TRUE(pass->Run(*ctx, model, mesh, {&m}, textures, *cache, *g).ok());
  const std::vector<glm::vec4> pos = Read(*ctx, g->position), nrm = Read(*ctx, g->normal),
                               alb = Read(*ctx, g->albedo), emi = Read(*ctx, g->emission);
  int covered = 0;
  for (int y = 0; y < kRes; ++y) {
    for (int x = 0; x < kRes; ++x) {
      const size_t i = static_cast<size_t>(y) * kRes + x;
      const bool inside = x >= 2 && x < 6 && y >= 2 && y < 6;
      ASSERT_EQ(pos[i].w, inside ? 1.0f : 0.0f) << x << "," << y;
      if (!inside) continue;
      ++covered;
      // Texel (x, y) sits at uv ((x + .5) / 8, (y + .5) / 8); the island spans uv [.25, .75].
      const glm::vec3 want = QuadTexelCentre(kSide, 4, x - 2, y - 2);
      EXPECT_NEAR(pos[i].x, want.x, 1e-5f);
      EXPECT_NEAR(pos[i].y, want.y, 1e-5f);
      EXPECT_NEAR(pos[i].z, want.z, 1e-5f);
      EXPECT_NEAR(nrm[i].y, 1.0f, 1e-6f);
      EXPECT_NEAR(alb[i].r, 0.5f * SrgbToLinear(128), 2e-3f);
      EXPECT_NEAR(alb[i].g, SrgbToLinear(64), 2e-3f);
      EXPECT_NEAR(alb[i].b, 1.0f, 2e-3f);
      EXPECT_NEAR(alb[i].a, 200.0f / 255.0f, 2e-3f);  // alpha is linear
      EXPECT_NEAR(emi[i].r, 4.0f, 1e-2f);
      EXPECT_NEAR(emi[i].g, 8.0f * SrgbToLinear(188), 1e-2f);
      EXPECT_NEAR(emi[i].b, 0.0f, 1e-6f);
    }
  }
  EXPECT_EQ(covered, 16);
}

}  // namespace
}  // namespace cloudgi
