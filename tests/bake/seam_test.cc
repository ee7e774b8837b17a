// Seam detection and stitching (server/bake/seams.h): CPU tests on painted lightmaps, and full
// bakes (lavapipe) of a quad split into two UV islands, a cylinder with one UV seam, a cube
// (creases stay sharp) and two coplanar quads of two models. Lightmaps are 32^2.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "absl/strings/str_format.h"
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
using testing::SeamsOf;
using testing::SplitQuadPatches;

constexpr int kRes = 32;

BakeInput SceneOf(const std::vector<MeshData>& meshes) {
  BakeInput in;
  for (size_t i = 0; i < meshes.size(); ++i) AddModel(in, absl::StrCat("m", i), meshes[i]);
  in.settings.resolution = kRes;
  return in;
}

// Paints a lightmap from a smooth field over the patches: every texel takes the field at its
// nearest patch's clamped world point, as the gutter fills texels outside an island.
Lightmap Paint(const std::vector<Patch>& patches, const std::string& id, int res = kRes) {
  Lightmap lm{id, res, res, std::vector<uint16_t>(static_cast<size_t>(res) * res * 3)};
  for (int y = 0; y < res; ++y) {
    for (int x = 0; x < res; ++x) {
      const glm::vec2 uv((x + 0.5f) / res, (y + 0.5f) / res);
      const Patch* best = &patches[0];
      for (const Patch& p : patches) {
        if (p.UvDistance(uv) < best->UvDistance(uv)) best = &p;
      }
      const glm::vec3 w = best->ClampedWorld(uv);
      const float f = 2.0f + std::sin(1.5f * w.x + 0.3f) + 0.1f * w.z;
      lm.Set(x, y, {f, 2.0f * f, 0.5f * f});
    }
  }
  return lm;
}

TEST(SeamDetectionTest, SplitQuadHasOneSeamAtTheIslandBorders) {
  const std::vector<SeamEdge> seams = SeamsOf(SceneOf({MeshOf(SplitQuadPatches())}));
  ASSERT_EQ(seams.size(), 1u);
  const SeamEdge& s = seams[0];
  EXPECT_EQ(s.a.model, 0u);
  EXPECT_EQ(s.b.model, 0u);
  // One side at u = 0.45, the other at u = 0.95, and the ends correspond (v reversed).
  const SeamSide& left = s.a.uv0.x < 0.5f ? s.a : s.b;
  const SeamSide& right = s.a.uv0.x < 0.5f ? s.b : s.a;
  EXPECT_NEAR(left.uv0.x, 0.45f, 1e-6f);
  EXPECT_NEAR(left.uv1.x, 0.45f, 1e-6f);
  EXPECT_NEAR(right.uv0.x, 0.95f, 1e-6f);
  EXPECT_NEAR(right.uv1.x, 0.95f, 1e-6f);
  EXPECT_NEAR(left.uv0.y + right.uv0.y, 1.0f, 1e-5f);
  EXPECT_NEAR(left.uv1.y + right.uv1.y, 1.0f, 1e-5f);
}

TEST(SeamDetectionTest, SharedUvEdgesAreNoSeams) {
  // One island: the diagonal and the outer border are no seams.
  EXPECT_TRUE(SeamsOf(SceneOf({testing::Quad(10)})).empty());
}

TEST(SeamDetectionTest, CubeCreasesStaySharp) {
  const BakeInput in = SceneOf({MeshOf(CubePatches())});
  EXPECT_TRUE(SeamsOf(in).empty());
  // The 12 edges are found as world-space matches; only the normal test rejects them.
  SeamOptions loose;
  loose.max_normal_angle_deg = 100.0f;
  EXPECT_EQ(SeamsOf(in, loose).size(), 12u);
}

TEST(SeamDetectionTest, CylinderSeamUsesShadingNormals) {
  // 16 sides: neighbouring faces are 22.5 degrees apart, but the smooth normals agree.
  const std::vector<SeamEdge> seams = SeamsOf(SceneOf({Cylinder(16)}));
  ASSERT_EQ(seams.size(), 1u);
  EXPECT_NEAR(std::abs(seams[0].a.uv0.x - seams[0].b.uv0.x), 0.9f, 1e-5f);
}

TEST(SeamDetectionTest, TouchingCoplanarModelsIncludingPartialOverlap) {
  const Patch left{{-5, 0, -5}, {5, 0, 0}, {0, 0, 10}, {0.05f, 0.05f}, {0.95f, 0.95f}};
  const Patch right{{0, 0, -5}, {5, 0, 0}, {0, 0, 10}, {0.05f, 0.05f}, {0.95f, 0.95f}};
  std::vector<SeamEdge> seams = SeamsOf(SceneOf({MeshOf({left}), MeshOf({right})}));
  ASSERT_EQ(seams.size(), 1u);
  EXPECT_NE(seams[0].a.model, seams[0].b.model);
  // A neighbour touching only z in [0, 5] of the edge: the seam covers that half.
  const Patch half{{0, 0, 0}, {5, 0, 0}, {0, 0, 5}, {0.05f, 0.05f}, {0.95f, 0.95f}};
  seams = SeamsOf(SceneOf({MeshOf({left}), MeshOf({half})}));
  ASSERT_EQ(seams.size(), 1u);
  const SeamSide& on_left = seams[0].a.model == 0 ? seams[0].a : seams[0].b;
  EXPECT_NEAR(std::abs(on_left.uv1.y - on_left.uv0.y), 0.45f, 1e-5f);
  // Moved 1 m up, the right quad no longer touches; tilted 45 degrees, it is a crease.
  Patch lifted = right;
  lifted.origin.y += 1.0f;
  EXPECT_TRUE(SeamsOf(SceneOf({MeshOf({left}), MeshOf({lifted})})).empty());
  Patch tilted = right;
  tilted.du = {3.5355f, 3.5355f, 0};
  EXPECT_TRUE(SeamsOf(SceneOf({MeshOf({left}), MeshOf({tilted})})).empty());
}

TEST(SeamDetectionTest, SeamsAcrossSearchRegionsAreFoundOnce) {
  // FindSeams works in 128 m columns over x and z (seams.cc, kSeamRegion). A row of 100 m quads
  // touching end to end at x = 100, 200 and 256 (a column border), all crossing the border at
  // z = 128: each seam once, the same as with the row 1 km away (other borders).
  const auto row = [](float dx) {
    std::vector<MeshData> meshes;
    for (const auto& [x0, x1] :
         {std::pair{0.0f, 100.0f}, {100.0f, 200.0f}, {200.0f, 256.0f}, {256.0f, 356.0f}}) {
      meshes.push_back(MeshOf(
          {Patch{{x0 + dx, 0, 120}, {x1 - x0, 0, 0}, {0, 0, 20}, {0.05f, 0.05f}, {0.95f, 0.95f}}}));
    }
    return SeamsOf(SceneOf(meshes));
  };
  const std::vector<SeamEdge> here = row(0.0f), away = row(-1000.0f);
  ASSERT_EQ(here.size(), 3u);
  ASSERT_EQ(away.size(), here.size());
  for (size_t i = 0; i < here.size(); ++i) {
    EXPECT_EQ(std::min(here[i].a.model, here[i].b.model), i) << i;
    EXPECT_EQ(std::max(here[i].a.model, here[i].b.model), i + 1) << i;
    EXPECT_EQ(here[i].a.model, away[i].a.model) << i;
    EXPECT_EQ(here[i].b.model, away[i].b.model) << i;
    EXPECT_NEAR(glm::length(here[i].a.uv0 - away[i].a.uv0), 0.0f, 1e-4f) << i;
    EXPECT_NEAR(glm::length(here[i].b.uv1 - away[i].b.uv1), 0.0f, 1e-4f) << i;
  }
}

TEST(SeamStitchTest, PaintedSplitQuadAgreesAfterStitching) {
  const std::vector<Patch> patches = SplitQuadPatches();
  const std::vector<SeamEdge> seams = SeamsOf(SceneOf({MeshOf(patches)}));
  std::vector<Lightmap> lms = {Paint(patches, "m0")};
  const std::vector<Lightmap> original = lms;
  const SeamMismatch before = MeasureSeams(seams, lms);
  StitchSeams(seams, lms);
  const SeamMismatch after = MeasureSeams(seams, lms);
  std::printf("painted split quad: mean |diff| %.5f -> %.5f (mean value %.4f)\n",
              before.mean_abs_diff, after.mean_abs_diff, after.mean_value);
  EXPECT_GT(before.mean_abs_diff, 0.01 * before.mean_value);  // the test can fail
  EXPECT_LT(after.mean_abs_diff, 0.01 * after.mean_value);
  // Only texels within a texel of the two seam columns change.
  for (int y = 0; y < kRes; ++y) {
    for (int x = 0; x < kRes; ++x) {
      const float u = (x + 0.5f) / kRes;
      if (std::abs(u - 0.45f) < 1.0f / kRes || std::abs(u - 0.95f) < 1.0f / kRes) continue;
      EXPECT_EQ(lms[0].At(x, y), original[0].At(x, y)) << x << "," << y;
    }
  }
  std::vector<Lightmap> again = original;  // deterministic
  StitchSeams(seams, again);
  EXPECT_EQ(again[0].texels, lms[0].texels);
}

TEST(SeamStitchTest, PaintedModelsAgreeAfterStitching) {
  const Patch left{{-5, 0, -5}, {5, 0, 0}, {0, 0, 10}, {0.05f, 0.05f}, {0.95f, 0.95f}};
  const Patch right{{0, 0, -5}, {5, 0, 0}, {0, 0, 10}, {0.05f, 0.05f}, {0.95f, 0.95f}};
  const std::vector<SeamEdge> seams = SeamsOf(SceneOf({MeshOf({left}), MeshOf({right})}));
  std::vector<Lightmap> lms = {Paint({left}, "m0"), Paint({right}, "m1")};
  const SeamMismatch before = MeasureSeams(seams, lms);
  StitchSeams(seams, lms);
  const SeamMismatch after = MeasureSeams(seams, lms);
  std::printf("painted two models: mean |diff| %.5f -> %.5f (mean value %.4f)\n",
              before.mean_abs_diff, after.mean_abs_diff, after.mean_value);
  EXPECT_GT(before.mean_abs_diff, 0.01 * before.mean_value);
  EXPECT_LT(after.mean_abs_diff, 0.01 * after.mean_value);
}

TEST(SeamStitchTest, SeparateGroupsCloseAsTheyWouldAlone) {
  // Two pairs of touching models 100 m apart: StitchSeams solves each group of seams on its own
  // (seam_stitch.cc, Components), so each pair's texels are the bits the pair gets baked alone.
  const auto pair = [](float x) {
    return std::pair{Patch{{x - 5, 0, -5}, {5, 0, 0}, {0, 0, 10}, {0.05f, 0.05f}, {0.95f, 0.95f}},
                     Patch{{x, 0, -5}, {5, 0, 0}, {0, 0, 10}, {0.05f, 0.05f}, {0.95f, 0.95f}}};
  };
  const auto [a0, a1] = pair(0.0f);
  const auto [b0, b1] = pair(100.0f);
  const std::vector<SeamEdge> both =
      SeamsOf(SceneOf({MeshOf({a0}), MeshOf({a1}), MeshOf({b0}), MeshOf({b1})}));
  std::vector<Lightmap> all = {Paint({a0}, "m0"), Paint({a1}, "m1"), Paint({b0}, "m2"),
                               Paint({b1}, "m3")};
  const std::vector<Lightmap> painted = all;
  StitchSeams(both, all);
  for (int g = 0; g < 2; ++g) {
    const auto [p0, p1] = g == 0 ? std::pair{a0, a1} : std::pair{b0, b1};
    std::vector<Lightmap> alone = {painted[2 * g], painted[2 * g + 1]};
    StitchSeams(SeamsOf(SceneOf({MeshOf({p0}), MeshOf({p1})})), alone);
    for (int k = 0; k < 2; ++k) {
      EXPECT_NE(alone[k].texels, painted[2 * g + k].texels) << "group " << g;  // it stitched
      EXPECT_EQ(alone[k].texels, all[2 * g + k].texels) << "group " << g << ", model " << k;
    }
  }
}

TEST(SeamStitchTest, ManyIslandsWithCornersAgreeQuickly) {
  // A 16 m floor of 1 m tiles, each its own island, scattered over a 16 x 16 UV grid (a fixed
  // permutation), so every tile border is a seam and four islands meet at each inner corner.
  constexpr int kTiles = 16, kSize = 256;
  std::vector<Patch> tiles;
  for (int i = 0; i < kTiles * kTiles; ++i) {
    const int cell = (i * 97 + 31) % (kTiles * kTiles);  // 97 is coprime to 256
    const glm::vec2 lo(static_cast<float>(cell % kTiles) / kTiles,
                       static_cast<float>(cell / kTiles) / kTiles);
    const float x = static_cast<float>(i % kTiles) - 8.0f,
                z = static_cast<float>(i / kTiles) - 8.0f;
    tiles.push_back({{x, 0, z}, {1, 0, 0}, {0, 0, 1}, lo + 0.1f / kTiles, lo + 0.9f / kTiles});
  }
  BakeInput in = SceneOf({MeshOf(tiles)});
  const std::vector<SeamEdge> seams = SeamsOf(in);
  EXPECT_EQ(seams.size(), 2u * kTiles * (kTiles - 1));
  std::vector<Lightmap> lms = {Paint(tiles, "m0", kSize)};
  const SeamMismatch before = MeasureSeams(seams, lms);
  StitchSeams(seams, lms);
  const SeamMismatch after = MeasureSeams(seams, lms);
  std::printf("painted 256 tiles: mean |diff| %.5f -> %.5f (mean value %.4f)\n",
              before.mean_abs_diff, after.mean_abs_diff, after.mean_value);
  EXPECT_GT(before.mean_abs_diff, 5 * after.mean_abs_diff);
  EXPECT_LT(after.mean_abs_diff, 0.01 * after.mean_value);
}

// A street of 12 quads, each its own model, touching end to end, and one model 100 m away with
// no seam. StitchSeamsInOrder gives StitchSeams' bits in any rank order, loads each model with a
// seam once and releases it once (the lone model never), and holds no more than the two models
// of the seam it solves: each seam here is its own component.
TEST(SeamStitchTest, InOrderHoldsOnlyTheModelsItSolvesAndGivesTheSameBits) {
  constexpr int kStreet = 12;
  std::vector<Patch> quads;
  std::vector<MeshData> meshes;
  for (int i = 0; i <= kStreet; ++i) {
    const float x = i < kStreet ? 5.0f * static_cast<float>(i) : 500.0f;
    quads.push_back({{x, 0, -5}, {5, 0, 0}, {0, 0, 10}, {0.05f, 0.05f}, {0.95f, 0.95f}});
    meshes.push_back(MeshOf({quads.back()}));
  }
  // Ids in scene (map) order = street order, so that SeamSide::model is the quad's index.
  BakeInput in;
  for (int i = 0; i <= kStreet; ++i) AddModel(in, absl::StrFormat("m%02d", i), meshes[i]);
  in.settings.resolution = kRes;
  const std::vector<SeamEdge> seams = SeamsOf(in);
  ASSERT_EQ(seams.size(), static_cast<size_t>(kStreet - 1));
  std::vector<Lightmap> painted;
  for (int i = 0; i <= kStreet; ++i) {
    painted.push_back(Paint({quads[i]}, absl::StrFormat("m%02d", i)));
  }
  std::vector<Lightmap> reference = painted;
  StitchSeams(seams, reference);
  const std::vector<glm::ivec2> sides(painted.size(), glm::ivec2(kRes));
  for (const bool reversed : {false, true}) {
    std::vector<int64_t> rank(painted.size());
    for (size_t i = 0; i < rank.size(); ++i) {
      rank[i] = reversed ? static_cast<int64_t>(rank.size() - i) : static_cast<int64_t>(i);
    }
    std::vector<Lightmap> out(painted.size());
    std::vector<int> loads(painted.size(), 0), releases(painted.size(), 0);
    int open = 0, most_open = 0;
    const SeamLightmapIo io{[&](size_t m) -> absl::StatusOr<Lightmap> {
                              ++loads[m];
                              most_open = std::max(most_open, ++open);
                              return painted[m];
                            },
                            [&](size_t m, Lightmap lm) {
                              ++releases[m];
                              --open;
                              out[m] = std::move(lm);
                              return absl::OkStatus();
                            }};
    SeamsHeld held;
    ASSERT_TRUE(StitchSeamsInOrder(seams, sides, rank, nullptr, io, &held).ok());
    EXPECT_EQ(most_open, 2) << "reversed " << reversed;
    EXPECT_EQ(held.lightmaps, 2u);
    EXPECT_EQ(held.bytes, 2 * kRes * kRes * 3 * 2);  // RGB half floats
    for (int i = 0; i < kStreet; ++i) {
      EXPECT_EQ(loads[i], 1) << "model " << i;
      EXPECT_EQ(releases[i], 1) << "model " << i;
      EXPECT_NE(out[i].texels, painted[i].texels) << "model " << i;  // it stitched
      EXPECT_EQ(out[i].texels, reference[i].texels) << "model " << i << ", reversed " << reversed;
    }
    EXPECT_EQ(loads[kStreet], 0);  // no seam: never read
  }

  // Reused models (`fixed`): a seam between two of them is not solved, so model 0 is never
  // read; model 1 is read for its seam with model 2 and keeps its bits.
  std::vector<bool> fixed(painted.size(), false);
  fixed[0] = fixed[1] = true;
  std::vector<int> loads(painted.size(), 0);
  std::vector<Lightmap> out(painted.size());
  const SeamLightmapIo io{[&](size_t m) -> absl::StatusOr<Lightmap> {
                            ++loads[m];
                            return painted[m];
                          },
                          [&](size_t m, Lightmap lm) {
                            out[m] = std::move(lm);
                            return absl::OkStatus();
                          }};
  std::vector<int64_t> rank(painted.size(), 0);
  ASSERT_TRUE(StitchSeamsInOrder(seams, sides, rank, &fixed, io).ok());
  EXPECT_EQ(loads[0], 0);
  EXPECT_EQ(loads[1], 1);
  EXPECT_EQ(out[1].texels, painted[1].texels);
  EXPECT_NE(out[2].texels, painted[2].texels);

  // A load's error ends the stitch with it; a lightmap not of its size is INTERNAL, named.
  const SeamLightmapIo failing{[&](size_t m) -> absl::StatusOr<Lightmap> {
                                 if (m == 3) return absl::NotFoundError("model 3 is gone");
                                 return painted[m];
                               },
                               io.release};
  EXPECT_EQ(StitchSeamsInOrder(seams, sides, rank, nullptr, failing).code(),
            absl::StatusCode::kNotFound);
  const SeamLightmapIo small{[&](size_t m) -> absl::StatusOr<Lightmap> {
                               if (m == 5) return Paint({quads[5]}, "m05", kRes / 2);
                               return painted[m];
                             },
                             io.release};
  const absl::Status wrong = StitchSeamsInOrder(seams, sides, rank, nullptr, small);
  EXPECT_EQ(wrong.code(), absl::StatusCode::kInternal);
  EXPECT_NE(wrong.message().find("'m05' is 16x16"), std::string::npos) << wrong.message();
}

}  // namespace
}  // namespace cloudgi
