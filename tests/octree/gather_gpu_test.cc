// The GPU gather against its CPU reference (same algorithm), determinism, the furnace and the
// leak on the GPU, and cuts far longer than one round (chunked across dispatches).
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>

#include "common/check.h"
#include "gather_test_util.h"
#include "octree_test_util.h"
#include "server/gpu/context.h"

namespace cloudgi {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;

gpu::Context& Ctx() {
  static gpu::Context* ctx = [] {
    absl::StatusOr<gpu::Context> c = gpu::Context::Create();
    CHECK_OK(c.status());
    return new gpu::Context(std::move(*c));
  }();
  return *ctx;
}

struct Both {
  std::vector<glm::vec3> gpu, cpu;
};

Both RunBoth(const std::vector<Surfel>& surfels, const std::vector<Receiver>& rx,
             const GatherOptions& o) {
  absl::StatusOr<Octree> tree = BuildOctreeCpu(surfels, BoundsOf(surfels, rx));
  EXPECT_TRUE(tree.ok()) << tree.status();
  Both b;
  const auto t0 = std::chrono::steady_clock::now();
  absl::StatusOr<std::vector<glm::vec3>> g = GatherIrradiance(Ctx(), *tree, surfels, rx, o);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("GPU gather: %zu surfels, %zu receivers, %d² cells: %.3f s (%.2f s per 10k)\n",
              surfels.size(), rx.size(), o.resolution, s, s * 1e4 / double(rx.size()));
  absl::StatusOr<std::vector<glm::vec3>> c = GatherIrradianceCpu(*tree, surfels, rx, o);
  EXPECT_TRUE(g.ok()) << g.status();
  EXPECT_TRUE(c.ok()) << c.status();
  if (g.ok()) b.gpu = *g;
  if (c.ok()) b.cpu = *c;
  return b;
}

// GPU = CPU per receiver and channel within 1e-4 of the receiver's brightest channel.
void ExpectEqual(const Both& b) {
  ASSERT_EQ(b.gpu.size(), b.cpu.size());
  for (size_t i = 0; i < b.cpu.size(); ++i) {
    const float scale = std::max({b.cpu[i].x, b.cpu[i].y, b.cpu[i].z, 1e-6f});
    for (int c = 0; c < 3; ++c) {
      ASSERT_NEAR(b.gpu[i][c], b.cpu[i][c], 1e-4f * scale) << "receiver " << i << " channel " << c;
    }
  }
}

std::vector<Surfel> ColouredRoom() {
  std::vector<Surfel> s = BoxRoom(glm::vec3(0.0f), 2.0f, 16, glm::vec3(0.2f));
  for (Surfel& sf : s) {
    sf.radiosity = glm::vec3(0.5f + sf.normal.x, 1.0f + 0.5f * sf.normal.y, 0.3f);
  }
  AddQuad(&s, glm::vec3(1.0f, 1.2f, 1.0f), glm::vec3(0.8f, 0, 0), glm::vec3(0, 0, 0.8f),
          glm::vec3(0, -1, 0), 8, glm::vec3(4.0f, 0.0f, 0.0f));
  return s;
}

TEST(GatherGpuTest, EqualsCpuReferenceInARoom) {
  const std::vector<Surfel> s = ColouredRoom();
  std::vector<Receiver> rx = SurfelReceivers(s, 7);
  for (const Receiver& r : RandomReceivers(100, glm::vec3(0.2f), glm::vec3(1.8f), 3)) {
    rx.push_back(r);
  }
  GatherOptions o;
  o.sky_radiance = glm::vec3(3.0f, 2.0f, 1.0f);
  ExpectEqual(RunBoth(s, rx, o));
  o.resolution = 32;
  o.jitter = true;
  ExpectEqual(RunBoth(s, std::vector<Receiver>(rx.begin(), rx.begin() + 200), o));
}

TEST(GatherGpuTest, EqualsCpuReferenceAcrossBatches) {
  // More receivers than one batch (1024), at 8² (one cell per invocation) to stay cheap.
  GatherOptions o;
  o.resolution = 8;
  o.sky_radiance = glm::vec3(2.0f);
  ExpectEqual(
      RunBoth(ColouredRoom(), RandomReceivers(1100, glm::vec3(0.1f), glm::vec3(1.9f), 31), o));
}

TEST(GatherGpuTest, EqualsCpuReferenceOnRandomClutter) {
  const Bounds box{glm::vec3(-2.0f), glm::vec3(2.0f)};
  const std::vector<Surfel> s = RandomSurfels(20000, box, 5, 97);  // with a crowded leaf
  GatherOptions o;
  o.sky_radiance = glm::vec3(1.0f);
  ExpectEqual(RunBoth(s, RandomReceivers(300, box.lo, box.hi, 9), o));
}

// Occlusion culling only leaves out disks no cell's ray can hit first: the GPU's E with it equals
// the GPU's without, on random clutter (disks of every orientation, overlapping) and the room,
// with the default cut and the bake's.
TEST(GatherGpuTest, OcclusionCullingChangesNothing) {
  const Bounds box{glm::vec3(-2.0f), glm::vec3(2.0f)};
  const std::vector<Surfel> clutter = RandomSurfels(20000, box, 5, 41);
  const std::vector<Surfel> room = ColouredRoom();
  GatherOptions plain;
  plain.sky_radiance = glm::vec3(1.0f, 2.0f, 3.0f);
  GatherOptions bake = plain;
  bake.max_solid_angle = 0.1f;
  bake.far_distance = 1.0f;  // the clutter's scale: beyond it, the bake's far-field rules
  bake.min_cosine = 0.25f;
  bake.jitter = true;
  for (const GatherOptions& o : {plain, bake}) {
    for (const std::vector<Surfel>* s : {&clutter, &room}) {
      const std::vector<Receiver> rx =
          s == &clutter ? RandomReceivers(300, box.lo, box.hi, 13) : SurfelReceivers(*s, 5);
      absl::StatusOr<Octree> tree = BuildOctreeCpu(*s, BoundsOf(*s, rx));
      ASSERT_TRUE(tree.ok()) << tree.status();
      GatherOptions all = o;
      all.occlusion_cull = false;
      absl::StatusOr<std::vector<glm::vec3>> culled = GatherIrradiance(Ctx(), *tree, *s, rx, o);
      absl::StatusOr<std::vector<glm::vec3>> full = GatherIrradiance(Ctx(), *tree, *s, rx, all);
      ASSERT_TRUE(culled.ok()) << culled.status();
      ASSERT_TRUE(full.ok()) << full.status();
      ExpectEqual(Both{*culled, *full});
    }
  }
}

TEST(GatherGpuTest, LongCutsSpanManyRounds) {
  // A tiny solid-angle limit: nearly every surfel becomes its own disk (~1,000 per receiver in
  // the room: many shared-memory chunks of 256; ~10,000 in the clutter: more than one round's
  // 8,192 disks at 16² and many rounds of 2,048 at 32²).
  const std::vector<Surfel> s = ColouredRoom();
  GatherOptions o;
  o.max_solid_angle = 1e-4f;
  o.sky_radiance = glm::vec3(50.0f);
  ExpectEqual(RunBoth(s, RandomReceivers(64, glm::vec3(0.3f), glm::vec3(1.7f), 21), o));
  const Bounds box{glm::vec3(-2.0f), glm::vec3(2.0f)};
  const std::vector<Surfel> clutter = RandomSurfels(20000, box, 5, 97);
  const std::vector<Receiver> rx = RandomReceivers(8, box.lo, box.hi, 23);
  ExpectEqual(RunBoth(clutter, rx, o));
  o.resolution = 32;
  ExpectEqual(RunBoth(clutter, rx, o));
}

TEST(GatherGpuTest, FurnaceLeakAndDeterminism) {
  const glm::vec3 radiosity(1.0f, 0.5f, 0.25f);
  const std::vector<Surfel> room = BoxRoom(glm::vec3(-1.0f), 2.0f, 16, radiosity);
  std::vector<Receiver> rx = RandomReceivers(200, glm::vec3(-0.9f), glm::vec3(0.9f), 13);
  for (const Receiver& r : SurfelReceivers(room, 5)) rx.push_back(r);
  absl::StatusOr<Octree> tree = BuildOctree(Ctx(), room, BoundsOf(room, rx));
  ASSERT_TRUE(tree.ok()) << tree.status();
  GatherOptions o;
  o.sky_radiance = glm::vec3(1000.0f);
  absl::StatusOr<std::vector<glm::vec3>> a = GatherIrradiance(Ctx(), *tree, room, rx, o);
  absl::StatusOr<std::vector<glm::vec3>> b = GatherIrradiance(Ctx(), *tree, room, rx, o);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(std::memcmp(a->data(), b->data(), a->size() * sizeof(glm::vec3)), 0);
  // Sky of 1000 cd/m² outside: with the walls black, ≤ 0.1 % of π·1000 may get in.
  std::vector<Surfel> black = room;
  for (Surfel& sf : black) sf.radiosity = glm::vec3(0.0f);
  absl::StatusOr<std::vector<glm::vec3>> dark = GatherIrradiance(Ctx(), *tree, black, rx, o);
  ASSERT_TRUE(dark.ok());
  for (size_t i = 0; i < rx.size(); ++i) {
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR((*a)[i][c], radiosity[c], 0.02f * radiosity[c]) << "receiver " << i;
    }
    EXPECT_LE((*dark)[i].x, 1e-3f * kPi * 1000.0f) << "receiver " << i;
  }
}

// A build told which nodes a gather's receivers never enter holds only the nodes the pruning
// keeps, and once pruned it is the whole build's pruned tree to the byte, in windows of any size:
// for a corner of the street, whose far field is beyond the cut's 32 m, and for ground beside a
// box, whose corners' nodes of mixed normals are nearer.
TEST(GatherGpuTest, ASealedBuildPrunesToTheSameTree) {
  const std::vector<Surfel> s = Street();
  for (const std::vector<Receiver>& rx : {StreetCornerReceivers(), StreetBoxReceivers()}) {
    const Bounds bounds = BoundsOf(s, rx);
    for (const uint32_t window : {0u, 300u}) {
      SetOctreeWindowLeavesForTesting(window);
      GatherOptions whole_cut = BakeLikeStreetOptions(), sealed_cut = whole_cut;
      absl::StatusOr<Octree> whole = BuildOctree(Ctx(), s, bounds);
      absl::StatusOr<Octree> sealed =
          BuildOctree(Ctx(), s, bounds, SealCellsForReceivers(s, rx, &sealed_cut));
      ASSERT_TRUE(whole.ok()) << whole.status();
      ASSERT_TRUE(sealed.ok()) << sealed.status();
      std::vector<Surfel> whole_s = s, sealed_s = s;
      SortSurfelsLikeTree(&*whole, &whole_s);
      SortSurfelsLikeTree(&*sealed, &sealed_s);
      const size_t built = sealed->nodes.size();
      const PruneStats stats = PruneForReceivers(&*whole, &whole_s, rx, &whole_cut);
      PruneForReceivers(&*sealed, &sealed_s, rx, &sealed_cut);
      std::printf("window %u: the whole build %zu nodes, the sealed one %zu; pruned, %zu\n", window,
                  stats.nodes_before, built, stats.nodes_after);
      EXPECT_EQ(built, stats.nodes_after);
      EXPECT_EQ(whole_cut.pad_area, sealed_cut.pad_area);
      ASSERT_EQ(whole->nodes.size(), sealed->nodes.size());
      ASSERT_EQ(whole->sh.size(), sealed->sh.size());
      ASSERT_EQ(whole_s.size(), sealed_s.size());
      EXPECT_EQ(whole->surfel_keys, sealed->surfel_keys);
      EXPECT_EQ(0, std::memcmp(whole->nodes.data(), sealed->nodes.data(),
                               whole->nodes.size() * sizeof(OctreeNode)));
      EXPECT_EQ(
          0, std::memcmp(whole->sh.data(), sealed->sh.data(), whole->sh.size() * sizeof(NodeSh)));
      EXPECT_EQ(0, std::memcmp(whole_s.data(), sealed_s.data(), whole_s.size() * sizeof(Surfel)));
      absl::StatusOr<std::vector<glm::vec3>> e =
          GatherIrradiance(Ctx(), *sealed, sealed_s, rx, sealed_cut);
      absl::StatusOr<std::vector<glm::vec3>> ref =
          GatherIrradiance(Ctx(), *whole, whole_s, rx, whole_cut);
      ASSERT_TRUE(e.ok()) << e.status();
      ASSERT_TRUE(ref.ok()) << ref.status();
      for (size_t i = 0; i < rx.size(); ++i) EXPECT_EQ((*e)[i], (*ref)[i]) << "receiver " << i;
    }
  }
  SetOctreeWindowLeavesForTesting(0);
}

// Back hits: inside a box whose surfels face outwards (a solid block seen from within), every
// cell sees the back of a surfel; inside an inward-facing room none does. GPU equals CPU.
TEST(GatherGpuTest, CountsCellsThatSeeBackFaces) {
  std::vector<Surfel> room = BoxRoom(glm::vec3(-1.0f), 2.0f, 8, glm::vec3(1.0f));
  std::vector<Surfel> block = room;
  for (Surfel& s : block) s.normal = -s.normal;  // the same walls facing out
  const std::vector<Receiver> rx = {{{0.1f, -0.3f, 0.2f}, {0, 1, 0}},
                                    {{0.5f, 0.4f, -0.6f}, {1, 0, 0}}};
  for (const auto& [surfels, want] : {std::pair{&room, 0.0f}, {&block, 1.0f}}) {
    absl::StatusOr<Octree> tree = BuildOctreeCpu(*surfels, BoundsOf(*surfels, rx));
    ASSERT_TRUE(tree.ok()) << tree.status();
    std::vector<float> gpu_back, cpu_back;
    ASSERT_TRUE(GatherIrradiance(Ctx(), *tree, *surfels, rx, {}, &gpu_back).ok());
    ASSERT_TRUE(GatherIrradianceCpu(*tree, *surfels, rx, {}, &cpu_back).ok());
    ASSERT_EQ(gpu_back.size(), rx.size());
    for (size_t i = 0; i < rx.size(); ++i) {
      EXPECT_EQ(gpu_back[i], cpu_back[i]) << i;
      EXPECT_NEAR(gpu_back[i], want, 0.02f) << i;
    }
  }
}

}  // namespace
}  // namespace cloudgi
