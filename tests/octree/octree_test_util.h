// Random surfels and structural checks shared by the octree tests.
#ifndef CLOUDGI_TESTS_OCTREE_OCTREE_TEST_UTIL_H_
#define CLOUDGI_TESTS_OCTREE_OCTREE_TEST_UTIL_H_

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "server/bake/octree/octree.h"

namespace cloudgi {

// `n` surfels uniformly in `bounds` with random unit normals, areas and radiosity; every
// `cluster_every`-th one (0 = none) is put at the same spot so one leaf gets many surfels.
inline std::vector<Surfel> RandomSurfels(size_t n, const Bounds& bounds, uint32_t seed,
                                         size_t cluster_every = 0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<Surfel> out(n);
  for (size_t i = 0; i < n; ++i) {
    Surfel& s = out[i];
    const glm::vec3 t(u(rng), u(rng), u(rng));
    s.position = bounds.lo + t * (bounds.hi - bounds.lo);
    if (cluster_every > 0 && i % cluster_every == 0) s.position = 0.5f * (bounds.lo + bounds.hi);
    glm::vec3 nrm(g(rng), g(rng), g(rng));
    if (glm::length(nrm) < 1e-3f) nrm = glm::vec3(0, 0, 1);
    s.normal = glm::normalize(nrm);
    s.area = 0.001f + 0.01f * u(rng);
    s.radiosity = glm::vec3(u(rng), u(rng), u(rng)) * 10.0f;
  }
  return out;
}

// Parent links, leaf ranges, per-level area sums and level sizes.
inline void ExpectWellFormed(const Octree& tree, const std::vector<Surfel>& surfels) {
  ASSERT_EQ(tree.surfel_order.size(), surfels.size());
  if (surfels.empty()) {
    EXPECT_TRUE(tree.nodes.empty());
    return;
  }
  ASSERT_EQ(tree.level_offset[0], 0u);
  ASSERT_EQ(tree.level_offset[1], 1u) << "one root";
  ASSERT_EQ(tree.level_offset[kOctreeLevels], tree.nodes.size());
  double total = 0.0;
  for (const Surfel& s : surfels) total += s.area;
  std::vector<int> seen(surfels.size(), 0);
  for (int level = 0; level < kOctreeLevels; ++level) {
    double level_area = 0.0;
    for (uint32_t j = tree.level_offset[level]; j < tree.level_offset[level + 1]; ++j) {
      const OctreeNode& node = tree.nodes[j];
      ASSERT_EQ(node.level, uint32_t(level)) << "node " << j;
      ASSERT_GT(node.count, 0u) << "node " << j;
      level_area += node.area;
      if (j > tree.level_offset[level]) {
        ASSERT_LT(tree.nodes[j - 1].key, node.key) << "node " << j;
      }
      if (node.is_leaf()) {
        for (uint32_t i = node.first; i < node.first + node.count; ++i) {
          ASSERT_EQ(tree.surfel_keys[i], node.key) << "leaf " << j << " surfel " << i;
          ++seen[tree.surfel_order[i]];
        }
        continue;
      }
      ASSERT_LE(node.count, 8u);
      ASSERT_GE(node.first, tree.level_offset[level + 1]);
      ASSERT_LE(node.first + node.count, tree.level_offset[level + 2]);
      for (uint32_t c = node.first; c < node.first + node.count; ++c) {
        ASSERT_EQ(tree.nodes[c].key >> 3, node.key) << "child " << c << " of node " << j;
      }
    }
    EXPECT_NEAR(level_area, total, 1e-4 * total) << "level " << level;
  }
  for (size_t i = 0; i < seen.size(); ++i) ASSERT_EQ(seen[i], 1) << "surfel " << i;
}

}  // namespace cloudgi

#endif  // CLOUDGI_TESTS_OCTREE_OCTREE_TEST_UTIL_H_
