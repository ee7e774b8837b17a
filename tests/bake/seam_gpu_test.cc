// Seam stitching in full bakes (lavapipe): each scene is baked with and without stitching and
// the two sides' bilinear samples are compared along every seam (MeasureSeams). 32^2 lightmaps.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "server/bake/bake.h"
#include "server/bake/seams.h"
#include "tests/bake/seam_scenes.h"
#include "tests/bake/test_scenes.h"

namespace cloudgi {
namespace {

using testing::AddLight;
using testing::AddModel;
using testing::CubePatches;
using testing::Cylinder;
using testing::MeshOf;
using testing::Patch;
using testing::PointRadiance;
using testing::SeamsOf;
using testing::SplitQuadPatches;

constexpr int kRes = 32;

struct Baked {
  std::vector<Lightmap> raw;       // stitch_seams = false
  std::vector<Lightmap> stitched;  // the default
};

Baked BakeBoth(BakeInput in) {
  Baked b;
  in.settings.stitch_seams = false;
  absl::StatusOr<BakeOutput> raw = Bake(in, nullptr);
  EXPECT_TRUE(raw.ok()) << raw.status();
  in.settings.stitch_seams = true;
  absl::StatusOr<BakeOutput> stitched = Bake(in, nullptr);
  EXPECT_TRUE(stitched.ok()) << stitched.status();
  if (raw.ok() && stitched.ok()) {
    b.raw = raw->lightmaps;
    b.stitched = stitched->lightmaps;
  }
  return b;
}

BakeInput SceneOf(const std::vector<MeshData>& meshes) {
  BakeInput in;
  for (size_t i = 0; i < meshes.size(); ++i) AddModel(in, absl::StrCat("m", i), meshes[i]);
  in.settings.resolution = kRes;
  return in;
}

// Before/after seam metric; the stitched seams agree to 1% of the mean sample.
void ExpectSeamsClose(const char* name, const std::vector<SeamEdge>& seams, const Baked& b) {
  ASSERT_FALSE(seams.empty());
  ASSERT_FALSE(b.raw.empty());
  const SeamMismatch before = MeasureSeams(seams, b.raw);
  const SeamMismatch after = MeasureSeams(seams, b.stitched);
  std::printf("%s: mean |diff| across seams %.5f (%.3f%%) -> %.5f (%.3f%%), mean value %.4f\n",
              name, before.mean_abs_diff, 100 * before.mean_abs_diff / before.mean_value,
              after.mean_abs_diff, 100 * after.mean_abs_diff / after.mean_value, after.mean_value);
  EXPECT_GT(after.mean_value, 0.1);  // the seam is lit
  EXPECT_GT(before.mean_abs_diff, after.mean_abs_diff);
  EXPECT_LT(after.mean_abs_diff, 0.01 * after.mean_value);
}

// Every texel whose centre lies on `patch` is within `tol` (relative) of the analytic value.
void ExpectAnalytic(const Lightmap& lm, const Patch& patch, const Light& l, float tol) {
  for (int y = 0; y < lm.height; ++y) {
    for (int x = 0; x < lm.width; ++x) {
      const glm::vec2 uv((x + 0.5f) / lm.width, (y + 0.5f) / lm.height);
      if (patch.UvDistance(uv) > 0) continue;
      const glm::vec3 p = patch.ClampedWorld(uv);
      const float want = PointRadiance(l, p, patch.Normal());
      EXPECT_NEAR(lm.At(x, y).r, want, tol * want + 1e-3f) << "texel " << x << "," << y;
    }
  }
}

TEST(SeamBakeTest, SplitQuadIslandsAgree) {
  BakeInput in = SceneOf({MeshOf(SplitQuadPatches())});
  Light& l = AddLight(in, "bulb", LightType::kPoint);
  l.intensity = 100.0f;
  l.position = {-1.5f, 2.0f, 1.0f};
  const Baked b = BakeBoth(in);
  ExpectSeamsClose("split quad", SeamsOf(in), b);
  ASSERT_FALSE(b.stitched.empty());
  // Stitching keeps the physics: every texel on the quad, seam rows included, within 5%.
  for (const Patch& p : SplitQuadPatches()) ExpectAnalytic(b.stitched[0], p, l, 0.05f);
}

TEST(SeamBakeTest, CylinderSeamAgrees) {
  BakeInput in = SceneOf({Cylinder(32)});
  Light& l = AddLight(in, "bulb", LightType::kPoint);
  l.intensity = 100.0f;
  l.position = {3.0f, 1.5f, -1.5f};  // sees the cut (angle 0, x = 1, z = 0) at about 30 degrees
  ExpectSeamsClose("cylinder", SeamsOf(in), BakeBoth(in));
}

TEST(SeamBakeTest, TouchingModelsAgree) {
  const Patch left{{-5, 0, -5}, {5, 0, 0}, {0, 0, 10}, {0.05f, 0.05f}, {0.95f, 0.95f}};
  const Patch right{{0, 0, -5}, {5, 0, 0}, {0, 0, 10}, {0.05f, 0.05f}, {0.95f, 0.95f}};
  BakeInput in = SceneOf({MeshOf({left}), MeshOf({right})});
  Light& l = AddLight(in, "bulb", LightType::kPoint);
  l.intensity = 100.0f;
  l.position = {0.7f, 2.0f, -1.0f};
  const Baked b = BakeBoth(in);
  ExpectSeamsClose("two models", SeamsOf(in), b);
  ASSERT_EQ(b.stitched.size(), 2u);
  ExpectAnalytic(b.stitched[0], left, l, 0.05f);
  ExpectAnalytic(b.stitched[1], right, l, 0.05f);
}

TEST(SeamBakeTest, CubeEdgesKeepTheirAnalyticDifference) {
  BakeInput in = SceneOf({MeshOf(CubePatches())});
  Light& l = AddLight(in, "bulb", LightType::kPoint);
  l.intensity = 200.0f;
  l.position = {3.0f, 3.5f, 2.5f};  // lights +x, +y and +z, each at its own angle
  const Baked b = BakeBoth(in);
  ASSERT_FALSE(b.stitched.empty());
  EXPECT_EQ(b.stitched[0].texels, b.raw[0].texels);  // no seam: the creases are untouched
  // Each lit face matches its own cosine up to its edges, so the faces differ as cosines say.
  const std::vector<Patch> faces = CubePatches();
  for (int f : {0, 2, 4}) ExpectAnalytic(b.stitched[0], faces[f], l, 0.02f);
}

}  // namespace
}  // namespace cloudgi
