// Helpers shared by the CPU reference and the GPU builder (not part of the API).
#ifndef CLOUDGI_SERVER_BAKE_OCTREE_OCTREE_INTERNAL_H_
#define CLOUDGI_SERVER_BAKE_OCTREE_OCTREE_INTERNAL_H_

#include <array>
#include <cstdint>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "server/bake/octree/octree.h"

namespace cloudgi {

// 1024 / (largest side of `bounds`): metres -> leaf cells; 0 for a point-sized box.
float MortonScale(const Bounds& bounds);

// Sets the means from the area-weighted sums (box centre and zero normal for zero area).
void FinishMeans(const glm::vec3& wpos, const glm::vec3& wnrm, OctreeNode* node);

// Folds a tree given bottom-up into Octree::nodes' layout. It stores only the nodes the folded
// tree keeps (leaves, and inner nodes of 2+ children) and lays them out in place, so a builder
// can hand it nodes as it reads them back and free them.
class FoldedTree {
 public:
  // What becomes of a node (index within its level, as added): kept, kept without children (a
  // cell that seals, or the chain of single-child cells under one), or never held.
  enum Fate : uint8_t { kLive = 0, kSealed = 1, kDead = 2 };
  // Per level, each node's fate (empty: all kLive). Set before the first Add.
  void SetFates(std::array<std::vector<uint8_t>, kOctreeLevels> fates) {
    fates_ = std::move(fates);
  }
  // Room for a tree of `leaves` leaves (a hint: the kept nodes are at most about twice that).
  void Reserve(size_t leaves);
  // The next node of its level and its SH. Each level's nodes come in key order, and an inner
  // node only once every child of it was added: a level whole after the one below (the CPU
  // reference), or window by window, a window's levels from the leaves up (the GPU builder).
  // An inner node's `first` indexes its level below. A leaf of one surfel keeps no SH
  // (OctreeNode::sh).
  void Add(const OctreeNode& node, const NodeSh& sh);
  // Add of each node of one level.
  void AddLevel(const std::vector<OctreeNode>& level, const std::vector<NodeSh>& sh);
  // tree->nodes breadth first from the root and tree->sh; empty when no node was added.
  // InternalError when the top level does not hold exactly one node.
  absl::Status Finish(Octree* tree);

 private:
  std::vector<OctreeNode> kept_;    // leaves and nodes of 2+ children; inner `first` into children_
  std::vector<NodeSh> sh_;          // of the kept nodes but leaves of one surfel
  std::vector<uint32_t> children_;  // kept_ indices
  // Per level, the kept_ node standing for each node added so far (4 bytes a node).
  std::array<std::vector<uint32_t>, kOctreeLevels> standing_;
  std::array<std::vector<uint8_t>, kOctreeLevels> fates_;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_OCTREE_OCTREE_INTERNAL_H_
