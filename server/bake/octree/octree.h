// The indirect-light octree (issue 4; docs/indirect.md): surfels sorted by 30-bit Morton key,
// nodes built bottom-up on the GPU, each carrying SH coefficients of projected area and power.
#ifndef CLOUDGI_SERVER_BAKE_OCTREE_OCTREE_H_
#define CLOUDGI_SERVER_BAKE_OCTREE_OCTREE_H_

#include <array>
#include <cstdint>
#include <functional>
#include <glm/glm.hpp>
#include <vector>

#include "absl/status/statusor.h"
#include "server/bake/lights.h"  // Bounds
#include "server/bake/octree/sh.h"
#include "server/bake/octree/surfel.h"
#include "server/gpu/context.h"

namespace cloudgi {

// Bits per axis of a leaf key; the leaf level is kOctreeDepth, the root level 0.
inline constexpr int kOctreeDepth = 10;
inline constexpr int kOctreeLevels = kOctreeDepth + 1;
// Upper bound on surfels per build: set when the leaf level's power SH (27 floats per node) had
// to fit one 128 MiB storage-buffer binding (lavapipe's maxStorageBufferRange). The lowest levels
// now go a window at a time (docs/indirect.md) and the surfels' 48 bytes each would allow 2.8 M;
// kept until a build that large has run. Tiles keep below it.
inline constexpr uint32_t kMaxOctreeSurfels = (128u << 20) / (3 * kShCoeffs * 4);

// A node's SH coefficients of its surfels' projected area and power.
struct NodeSh {
  std::array<float, kShCoeffs> area{};       // of Σ A_i |d·n_i|, m²
  std::array<float, 3 * kShCoeffs> power{};  // of Σ B_i A_i max(d·n_i, 0), lm; [rgb*9 + k]
};

// OctreeNode::sh of a leaf that holds one surfel.
inline constexpr uint32_t kSurfelSh = 0xffffffffu;

struct OctreeNode {
  uint32_t key = 0;    // the node's cell: Morton key >> 3·(kOctreeDepth − level)
  uint32_t level = 0;  // 0 = root cell .. kOctreeDepth = leaf
  // Inner nodes: children are nodes[first .. first+count). Leaves: surfels
  // surfel_order[first .. first+count) (indices into the input vector).
  uint32_t first = 0;
  uint32_t count = 0;
  float area = 0.0f;              // Σ A_i, m²
  glm::vec3 lo{0.0f}, hi{0.0f};   // bounds of the surfel positions, world m
  glm::vec3 mean_position{0.0f};  // Σ A_i p_i / Σ A_i (box centre when the area is 0)
  glm::vec3 mean_normal{0.0f};    // Σ A_i n_i / Σ A_i, NOT normalised: length 1 = all aligned
  // Its SH: Octree::sh[sh], or kSurfelSh for a leaf of one surfel, whose SH is its surfel's
  // (SurfelSh), made when the gather needs it. Nearly every leaf holds one surfel (an interior
  // tile of the 1 km² city: 18,993 of 19,012 leaves, of 28,481 nodes), and the SH was 144 of a
  // node's 212 bytes: 2.6 MiB of that tile's 5.8 MiB tree, held through its gather.
  uint32_t sh = kSurfelSh;

  bool is_leaf() const { return level == kOctreeDepth; }
};

// The SH of a leaf of one surfel.
NodeSh SurfelNodeSh(const Surfel& surfel);

struct Octree {
  Bounds bounds;  // as given; keys quantise the cube of side max extent anchored at bounds.lo
  // Breadth first from the root, each inner node's children contiguous and in key order. A cell
  // with one child cell is folded into it: the child holds the same surfels and the same sums,
  // so every inner node has 2..8 children, and its children may lie several levels below it.
  // Surfels sparser than the key grid (a world-wide coarse cloud, metres apart on a ~1 m grid)
  // would otherwise each sit at the end of a chain of single-child cells: the 1 km² city's coarse
  // cloud had 3.8 nodes per surfel, folded 1.5 (docs/indirect.md). Empty for no surfels.
  std::vector<OctreeNode> nodes;
  std::vector<NodeSh> sh;              // of the nodes that are not leaves of one surfel
  std::vector<uint32_t> surfel_order;  // input indices sorted by (key, index)
  std::vector<uint32_t> surfel_keys;   // leaf key of surfel_order[i]

  // nodes[j]'s SH; `surfels` are those the tree was built from.
  NodeSh ShOf(size_t j, const std::vector<Surfel>& surfels) const;
};

// Interleaves the low 10 bits of x, y, z as ...z1y1x1z0y0x0 (x in bit 0).
uint32_t MortonEncode(uint32_t x, uint32_t y, uint32_t z);
// The leaf key of `p`: cell = floor((p − lo) · 1024 / max extent), clamped to 0..1023.
uint32_t MortonKeyOf(const glm::vec3& p, const Bounds& bounds);

// InvalidArgument naming the first bad surfel (non-finite data, negative area, non-unit normal,
// position outside `bounds`) or bad bounds; ResourceExhausted above kMaxOctreeSurfels.
absl::Status ValidateOctreeInput(const std::vector<Surfel>& surfels, const Bounds& bounds);

// Whether a node is one a gather never descends into (SealCellsForReceivers, gather.h), from
// what the build knows of it before its sums: the box [lo, hi] of its surfel positions (world m,
// the node's own lo and hi) and a lower bound on the length of the mean_normal its float sums
// will give (0 when its area is 0).
using CellSealFn =
    std::function<bool(const glm::dvec3& lo, const glm::dvec3& hi, double least_mean_normal)>;

// The GPU builder (compute shaders): Morton keys, LSD radix sort, unique/compact per level,
// node aggregation; the nodes are read back. Deterministic: equal inputs give bit-equal output.
// With `seal`, the tree holds no node below a cell it seals: the node standing for that cell
// keeps its sums and no children, and the leaves below it (so their surfels) are in no node's
// range. It is then the whole tree less subtrees that such a gather never enters, which are never
// held on the host (docs/indirect.md, "Pruning").
absl::StatusOr<Octree> BuildOctree(const gpu::Context& ctx, const std::vector<Surfel>& surfels,
                                   const Bounds& bounds, const CellSealFn& seal = nullptr);
// The GPU builder sums the lowest levels a window of at most this many leaves at a time (1024;
// 0 restores it); a window always holds at least one whole cell of its top level. Tests only.
void SetOctreeWindowLeavesForTesting(uint32_t leaves);

// Reorders `surfels` (the input `tree` was built from) into the tree's sorted order and makes
// surfel_order the identity: the tree is then the one built from the reordered surfels, and the
// gather reads them in place instead of a sorted copy (gather.h).
void SortSurfelsLikeTree(Octree* tree, std::vector<Surfel>* surfels);

// The CPU reference with the same layout and summation order (tests).
absl::StatusOr<Octree> BuildOctreeCpu(const std::vector<Surfel>& surfels, const Bounds& bounds);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_OCTREE_OCTREE_H_
