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

// The folded breadth-first layout (octree.h): every surfel in exactly one leaf of its key,
// children after their parent, in key order, inside the parent's cell and at least two per
// inner node; each inner node's area the sum of its children's, the root's the sum of all.
inline void ExpectWellFormed(const Octree& tree, const std::vector<Surfel>& surfels) {
  ASSERT_EQ(tree.surfel_order.size(), surfels.size());
  if (surfels.empty()) {
    EXPECT_TRUE(tree.nodes.empty());
    return;
  }
  ASSERT_FALSE(tree.nodes.empty());
  double total = 0.0;
  for (const Surfel& s : surfels) total += s.area;
  EXPECT_NEAR(tree.nodes[0].area, total, 1e-4 * total) << "root";
  std::vector<int> seen(surfels.size(), 0);
  std::vector<int> parents(tree.nodes.size(), 0);
  std::vector<int> sh_used(tree.sh.size(), 0);
  for (uint32_t j = 0; j < tree.nodes.size(); ++j) {
    const OctreeNode& node = tree.nodes[j];
    ASSERT_LE(node.level, uint32_t(kOctreeDepth)) << "node " << j;
    ASSERT_GT(node.count, 0u) << "node " << j;
    // A leaf of one surfel keeps no SH; every other node its own entry.
    if (node.is_leaf() && node.count == 1) {
      ASSERT_EQ(node.sh, kSurfelSh) << "leaf " << j;
    } else {
      ASSERT_LT(node.sh, tree.sh.size()) << "node " << j;
      ++sh_used[node.sh];
    }
    if (node.is_leaf()) {
      for (uint32_t i = node.first; i < node.first + node.count; ++i) {
        ASSERT_LT(i, surfels.size()) << "leaf " << j;
        ASSERT_EQ(tree.surfel_keys[i], node.key) << "leaf " << j << " surfel " << i;
        ++seen[tree.surfel_order[i]];
      }
      continue;
    }
    ASSERT_GE(node.count, 2u) << "node " << j << " has one child: it should be folded";
    ASSERT_LE(node.count, 8u) << "node " << j;
    ASSERT_GT(node.first, j) << "node " << j;
    ASSERT_LE(node.first + node.count, tree.nodes.size()) << "node " << j;
    double area = 0.0;
    for (uint32_t c = node.first; c < node.first + node.count; ++c) {
      const OctreeNode& child = tree.nodes[c];
      ++parents[c];
      ASSERT_GT(child.level, node.level) << "child " << c << " of node " << j;
      ASSERT_EQ(child.key >> (3 * (child.level - node.level)), node.key)
          << "child " << c << " of node " << j;
      if (c > node.first) {
        const OctreeNode& prev = tree.nodes[c - 1];
        ASSERT_LT(prev.key >> (3 * (prev.level - node.level - 1)),
                  child.key >> (3 * (child.level - node.level - 1)))
            << "children of node " << j << " out of key order";
      }
      area += child.area;
    }
    EXPECT_NEAR(node.area, area, 1e-4 * std::max(area, 1e-6)) << "node " << j;
  }
  for (size_t c = 1; c < parents.size(); ++c) ASSERT_EQ(parents[c], 1) << "node " << c;
  for (size_t i = 0; i < seen.size(); ++i) ASSERT_EQ(seen[i], 1) << "surfel " << i;
  for (size_t k = 0; k < sh_used.size(); ++k) ASSERT_EQ(sh_used[k], 1) << "SH " << k;
}

}  // namespace cloudgi

#endif  // CLOUDGI_TESTS_OCTREE_OCTREE_TEST_UTIL_H_
