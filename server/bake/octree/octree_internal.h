// Helpers shared by the CPU reference and the GPU builder (not part of the API).
#ifndef CLOUDGI_SERVER_BAKE_OCTREE_OCTREE_INTERNAL_H_
#define CLOUDGI_SERVER_BAKE_OCTREE_OCTREE_INTERNAL_H_

#include <vector>

#include "absl/status/statusor.h"
#include "server/bake/octree/octree.h"

namespace cloudgi {

// 1024 / (largest side of `bounds`): metres -> leaf cells; 0 for a point-sized box.
float MortonScale(const Bounds& bounds);

// Sets the means from the area-weighted sums (box centre and zero normal for zero area).
void FinishMeans(const glm::vec3& wpos, const glm::vec3& wnrm, OctreeNode* node);

// Folds a tree given level by level into Octree::nodes' layout. It stores only the nodes the
// folded tree keeps (leaves, and inner nodes of 2+ children) and lays them out in place, so a
// builder can hand it each level's nodes one by one and free the level.
class FoldedTree {
 public:
  // Starts the next level, from the leaves (kOctreeDepth, the first call) up to the root (0).
  void BeginLevel(size_t count);
  // The level's next node and its SH, in key order; an inner node's `first` indexes the level
  // before. A leaf of one surfel keeps no SH (OctreeNode::sh).
  void Add(const OctreeNode& node, const NodeSh& sh);
  // BeginLevel + Add of each node.
  void AddLevel(const std::vector<OctreeNode>& level, const std::vector<NodeSh>& sh);
  // tree->nodes breadth first from the root and tree->sh; empty when no node was added.
  // InternalError when the top level does not hold exactly one node.
  absl::Status Finish(Octree* tree);

 private:
  std::vector<OctreeNode> kept_;    // leaves and nodes of 2+ children; inner `first` into children_
  std::vector<NodeSh> sh_;          // of the kept nodes but leaves of one surfel
  std::vector<uint32_t> children_;  // kept_ indices
  std::vector<uint32_t> below_;     // the kept_ node standing for each node of the level before
  std::vector<uint32_t> standing_;  // the same for the level being added
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_OCTREE_OCTREE_INTERNAL_H_
