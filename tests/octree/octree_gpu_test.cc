// The GPU octree against the CPU reference, determinism and the radix sort's order.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <numeric>

#include "common/check.h"
#include "octree_test_util.h"
#include "server/gpu/context.h"

namespace cloudgi {
namespace {

const Bounds kBox{glm::vec3(-3.0f, 0.0f, -1.0f), glm::vec3(5.0f, 2.5f, 4.0f)};

gpu::Context& Ctx() {
  static gpu::Context* ctx = [] {
    absl::StatusOr<gpu::Context> c = gpu::Context::Create();
    CHECK_OK(c.status());
    return new gpu::Context(std::move(*c));
  }();
  return *ctx;
}

// Floats within 1e-5 of the magnitude at stake: the value itself or `scale` (the node's own
// area-based size), so sums that cancel towards zero are not held to a relative bound.
void ExpectClose(float gpu, float cpu, float scale, const char* what, size_t node) {
  const float tol = 1e-5f * std::max(std::abs(cpu), scale);
  ASSERT_NEAR(gpu, cpu, tol) << what << " of node " << node;
}

void ExpectMatchesReference(const Octree& g, const Octree& c, const std::vector<Surfel>& s) {
  ASSERT_EQ(g.surfel_order, c.surfel_order);
  ASSERT_EQ(g.surfel_keys, c.surfel_keys);
  ASSERT_EQ(g.nodes.size(), c.nodes.size());
  for (size_t j = 0; j < g.nodes.size(); ++j) {
    const OctreeNode& a = g.nodes[j];
    const OctreeNode& b = c.nodes[j];
    ASSERT_EQ(a.key, b.key) << "node " << j;
    ASSERT_EQ(a.level, b.level) << "node " << j;
    ASSERT_EQ(a.first, b.first) << "node " << j;
    ASSERT_EQ(a.count, b.count) << "node " << j;
    ExpectClose(a.area, b.area, 0.0f, "area", j);
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(a.lo[k], b.lo[k]) << "lo of node " << j;  // min/max are exact
      ASSERT_EQ(a.hi[k], b.hi[k]) << "hi of node " << j;
      ExpectClose(a.mean_position[k], b.mean_position[k], 10.0f, "mean position", j);
      ExpectClose(a.mean_normal[k], b.mean_normal[k], 1.0f, "mean normal", j);
    }
    // Leaves of one surfel keep no SH (both make it from the surfel), the rest the same entry.
    ASSERT_EQ(a.sh, b.sh) << "node " << j;
    const NodeSh x = g.ShOf(j, s), y = c.ShOf(j, s);
    for (int k = 0; k < kShCoeffs; ++k) ExpectClose(x.area[k], y.area[k], b.area, "sh_area", j);
    for (int k = 0; k < 3 * kShCoeffs; ++k) {
      ExpectClose(x.power[k], y.power[k], 10.0f * b.area, "sh_power", j);
    }
  }
}

TEST(OctreeGpuTest, MatchesCpuReferenceOn100kSurfels) {
  const std::vector<Surfel> s = RandomSurfels(100000, kBox, 42);
  absl::StatusOr<Octree> g = BuildOctree(Ctx(), s, kBox);
  ASSERT_TRUE(g.ok()) << g.status();
  absl::StatusOr<Octree> c = BuildOctreeCpu(s, kBox);
  ASSERT_TRUE(c.ok()) << c.status();
  ExpectWellFormed(*g, s);
  ExpectMatchesReference(*g, *c, s);
}

TEST(OctreeGpuTest, SortedOrderEqualsStableSortByKey) {
  // Few distinct keys (clustered points) so ties dominate: the index must break them.
  std::vector<Surfel> s = RandomSurfels(30000, kBox, 3);
  for (size_t i = 0; i < s.size(); ++i)
    s[i].position = kBox.lo + glm::vec3(float(i % 7) * 1.1f, 0.5f, 0.5f);
  absl::StatusOr<Octree> g = BuildOctree(Ctx(), s, kBox);
  ASSERT_TRUE(g.ok()) << g.status();
  std::vector<uint32_t> keys(s.size()), order(s.size());
  for (size_t i = 0; i < s.size(); ++i) keys[i] = MortonKeyOf(s[i].position, kBox);
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(),
                   [&](uint32_t a, uint32_t b) { return keys[a] < keys[b]; });
  EXPECT_EQ(g->surfel_order, order);
  // 7 leaves of ~4300 surfels: leaf aggregation runs in several chunked dispatches.
  EXPECT_EQ(std::count_if(g->nodes.begin(), g->nodes.end(),
                          [](const OctreeNode& node) { return node.is_leaf(); }),
            7);
  absl::StatusOr<Octree> c = BuildOctreeCpu(s, kBox);
  ASSERT_TRUE(c.ok()) << c.status();
  ExpectWellFormed(*g, s);
  ExpectMatchesReference(*g, *c, s);
}

TEST(OctreeGpuTest, TwoBuildsAreBitIdentical) {
  const std::vector<Surfel> s = RandomSurfels(50000, kBox, 9, 13);
  absl::StatusOr<Octree> a = BuildOctree(Ctx(), s, kBox);
  absl::StatusOr<Octree> b = BuildOctree(Ctx(), s, kBox);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->nodes.size(), b->nodes.size());
  EXPECT_EQ(a->surfel_order, b->surfel_order);
  for (size_t j = 0; j < a->nodes.size(); ++j) {
    const OctreeNode& x = a->nodes[j];
    const OctreeNode& y = b->nodes[j];
    ASSERT_EQ(std::memcmp(&x.area, &y.area, sizeof(float)), 0) << j;
    ASSERT_EQ(std::memcmp(&x.mean_position, &y.mean_position, sizeof(glm::vec3)), 0) << j;
    ASSERT_EQ(std::memcmp(&x.mean_normal, &y.mean_normal, sizeof(glm::vec3)), 0) << j;
    ASSERT_EQ(x.sh, y.sh) << j;
  }
  ASSERT_EQ(a->sh.size(), b->sh.size());
  for (size_t j = 0; j < a->sh.size(); ++j) {
    ASSERT_EQ(std::memcmp(&a->sh[j], &b->sh[j], sizeof(NodeSh)), 0) << "SH " << j;
  }
}

void ExpectBitIdentical(const Octree& a, const Octree& b) {
  ASSERT_EQ(a.nodes.size(), b.nodes.size());
  EXPECT_EQ(a.surfel_order, b.surfel_order);
  for (size_t j = 0; j < a.nodes.size(); ++j) {
    const OctreeNode& x = a.nodes[j];
    const OctreeNode& y = b.nodes[j];
    ASSERT_EQ(x.key, y.key) << j;
    ASSERT_EQ(x.first, y.first) << j;
    ASSERT_EQ(x.count, y.count) << j;
    ASSERT_EQ(std::memcmp(&x.area, &y.area, sizeof(float)), 0) << j;
    ASSERT_EQ(std::memcmp(&x.lo, &y.lo, sizeof(glm::vec3)), 0) << j;
    ASSERT_EQ(std::memcmp(&x.hi, &y.hi, sizeof(glm::vec3)), 0) << j;
    ASSERT_EQ(std::memcmp(&x.mean_position, &y.mean_position, sizeof(glm::vec3)), 0) << j;
    ASSERT_EQ(std::memcmp(&x.mean_normal, &y.mean_normal, sizeof(glm::vec3)), 0) << j;
    ASSERT_EQ(x.sh, y.sh) << j;
  }
  ASSERT_EQ(a.sh.size(), b.sh.size());
  for (size_t j = 0; j < a.sh.size(); ++j) {
    ASSERT_EQ(std::memcmp(&a.sh[j], &b.sh[j], sizeof(NodeSh)), 0) << "SH " << j;
  }
}

// The lowest levels are summed a window of cells at a time: a window per cell, the default and
// one window for the whole tree give the same bits, and the reference's tree.
TEST(OctreeGpuTest, WindowsOfAnySizeBuildTheSameBits) {
  const std::vector<Surfel> s = RandomSurfels(40000, kBox, 17);
  absl::StatusOr<Octree> usual = BuildOctree(Ctx(), s, kBox);
  ASSERT_TRUE(usual.ok()) << usual.status();
  for (const uint32_t leaves : {1u, 300u, 1u << 30}) {
    SetOctreeWindowLeavesForTesting(leaves);
    absl::StatusOr<Octree> windowed = BuildOctree(Ctx(), s, kBox);
    SetOctreeWindowLeavesForTesting(0);
    ASSERT_TRUE(windowed.ok()) << windowed.status();
    SCOPED_TRACE(leaves);
    ExpectBitIdentical(*windowed, *usual);
  }
  absl::StatusOr<Octree> c = BuildOctreeCpu(s, kBox);
  ASSERT_TRUE(c.ok()) << c.status();
  ExpectWellFormed(*usual, s);
  ExpectMatchesReference(*usual, *c, s);
}

TEST(OctreeGpuTest, SmallAndEmptyInputs) {
  absl::StatusOr<Octree> empty = BuildOctree(Ctx(), {}, kBox);
  ASSERT_TRUE(empty.ok()) << empty.status();
  EXPECT_TRUE(empty->nodes.empty());
  for (size_t n : {1u, 2u, 2047u, 2049u}) {
    const std::vector<Surfel> s = RandomSurfels(n, kBox, uint32_t(n));
    absl::StatusOr<Octree> g = BuildOctree(Ctx(), s, kBox);
    ASSERT_TRUE(g.ok()) << g.status();
    absl::StatusOr<Octree> c = BuildOctreeCpu(s, kBox);
    ASSERT_TRUE(c.ok());
    ExpectWellFormed(*g, s);
    ExpectMatchesReference(*g, *c, s);
  }
  std::vector<Surfel> bad = RandomSurfels(3, kBox, 1);
  bad[1].area = NAN;
  EXPECT_EQ(BuildOctree(Ctx(), bad, kBox).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace cloudgi
