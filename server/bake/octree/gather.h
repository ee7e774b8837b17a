// The indirect gather (issue 4; docs/indirect.md, "Gather"): per receiver, a solid-angle cut of
// the octree rasterised into one hemispherical micro-buffer with depth, irradiance = π × the
// mean radiance of its cosine-distributed cells; cells that see nothing see the sky.
#ifndef CLOUDGI_SERVER_BAKE_OCTREE_GATHER_H_
#define CLOUDGI_SERVER_BAKE_OCTREE_GATHER_H_

#include <cstdint>
#include <glm/glm.hpp>
#include <vector>

#include "absl/status/statusor.h"
#include "server/bake/octree/octree.h"
#include "server/bake/octree/surfel.h"
#include "server/gpu/context.h"

namespace cloudgi {

// A point that gathers light: world metres, unit normal (the hemisphere it integrates over).
struct Receiver {
  glm::vec3 position{0.0f};
  glm::vec3 normal{0.0f, 0.0f, 1.0f};
};

struct GatherOptions {
  glm::vec3 sky_radiance{0.0f};  // cd/m² (linear RGB), seen by cells that hit nothing
  // Micro-buffer cells per side (a multiple of 8 in 8..32): resolution² cells of equal
  // cosine-weighted solid angle (concentric map of the square onto the disk, lifted to the
  // hemisphere).
  int resolution = 16;
  // A node whose bounding sphere (positions padded by the largest disk radius) subtends less than
  // this solid angle (π R² / d², sr) is used as one SH disk; nearer nodes descend.
  float max_solid_angle = 0.03f;
  // < 1 (with far_distance > 0): from far_distance on, the cut weighs a node's solid angle by the
  // largest cosine to the receiver's normal within its bounding sphere, but by no less than
  // this. The cells have equal cosine-weighted solid angle, so low over the horizon they are
  // wider (at 16² the outer ring spans 0–29° of elevation, its rays rise 20°), and a node there
  // adds only cos × its solid angle to E. 1: the plain solid angle.
  float min_cosine = 1.0f;
  // > 0: from this distance (m, receiver to node centre) on, a node of spread normals within
  // max_solid_angle is one disk whichever way it faces (ClassifyNode: nearer, it must also be
  // seen from outside a closed surface, or subtend 1/8 of the limit). 0: never.
  float far_distance = 0.0f;
  // Disk radius = disk_factor · sqrt(area / π). sqrt(π/2) ≈ 1.2533 is the least that covers a
  // square grid of surfels without holes; 1.3 leaves a margin (docs/indirect.md).
  float disk_factor = 1.3f;
  // The receiver's origin moves this fraction of the largest disk radius along its normal, so
  // it never sees its own (or a coplanar) surfel.
  float offset_factor = 0.05f;
  // > 0: node bounds are padded (and the origin offset) by the disk radius of a surfel of this
  // area (m²) instead of the largest surfel's (PruneForReceivers sets it). A tiled bake passes its
  // fine surfels' largest, so the coarse cloud's large surfels beyond the margin do not change how
  // the near field is cut (measured: with them in the pad a tile's 99th-percentile texel moved 10 %
  // from the untiled bake; without, 3.6 %). The price: a far disk larger than this pad may be
  // culled where it rises above a receiver's tangent plane by less than its radius minus the pad.
  float pad_area = 0.0f;
  // true: the cut is walked nearest first and skips every node and disk that no cell's ray can
  // reach in front of the disks already taken (CollectCut). Exact: each cell's nearest hit, and
  // so E and back_fraction, are those of the full cut (up to float rounding at disk rims and
  // equal depths); only the disks hidden behind others (a city's far field behind its near
  // walls) or falling between the cells' rays are left out of the raster.
  bool occlusion_cull = true;
  // false: rays through cell centres. true: one of 16 fixed stratified-jitter patterns per
  // receiver (receiver index mod 16), trading grid aliasing for noise.
  bool jitter = false;
};

// E_in (lux, linear RGB) per receiver from the surfels' radiosity (lm/m², radiance B/π) and the
// sky. `tree` must be built from `surfels`. `back_fraction` (optional) receives per receiver the
// fraction of its cells whose nearest hit is the back of a surfel: near 1 for a point inside
// closed geometry (the floor under a box), whose light nobody sees. InvalidArgument names a bad
// receiver or option; ResourceExhausted when the tree does not fit one storage binding
// (kMaxGatherNodes) or one receiver's cut exceeds one batch's element binding, ~350,000 disks
// (raise max_solid_angle). Needs subgroup ballot/arithmetic.
absl::StatusOr<std::vector<glm::vec3>> GatherIrradiance(
    const gpu::Context& ctx, const Octree& tree, const std::vector<Surfel>& surfels,
    const std::vector<Receiver>& receivers, const GatherOptions& options,
    std::vector<float>* back_fraction = nullptr);

// Nodes and surfels before and after PruneForReceivers.
struct PruneStats {
  size_t nodes_before = 0, nodes_after = 0;
  size_t surfels_before = 0, surfels_after = 0;
};

// Cuts `tree` (built from `surfels`, which SortSurfelsLikeTree has put in its order) down to what
// a gather for `receivers` with `*options` can reach: below every node that no receiver anywhere
// in the receivers' bounding box descends into (its padded solid angle from the box's nearest
// point within the cut's limit), the subtree goes, and with it the surfels only it held; the node
// keeps its own sums, the disk the cut takes. Each receiver's cut, and so E, is unchanged. Sets
// options->pad_area to the pad the whole tree gave, for the gather to use. A tile's far field
// seen from its receivers keeps only the nodes its cuts can take, their number growing with the
// logarithm of the world's size rather than its area (docs/indirect.md, "Pruning").
PruneStats PruneForReceivers(Octree* tree, std::vector<Surfel>* surfels,
                             const std::vector<Receiver>& receivers, GatherOptions* options);

// The same test for a node of the build (BuildOctree's `seal`), on the box its sums will have;
// a node counts as flat only where its mean normal clears the threshold by more than the float
// sums can move it, so a node the build seals is one the pruning would. The build then never
// holds what the pruning would drop, and the pruning afterwards drops only the surfels: the tree
// is the one the whole build and the pruning give. Sets options->pad_area as PruneForReceivers
// does, from `surfels` (those the tree is built from); null for no receivers.
CellSealFn SealCellsForReceivers(const std::vector<Surfel>& surfels,
                                 const std::vector<Receiver>& receivers, GatherOptions* options);

// The CPU reference of the same algorithm (same cut, cells and order of sums; tests).
absl::StatusOr<std::vector<glm::vec3>> GatherIrradianceCpu(
    const Octree& tree, const std::vector<Surfel>& surfels, const std::vector<Receiver>& receivers,
    const GatherOptions& options, std::vector<float>* back_fraction = nullptr);

// Brute-force Monte Carlo (tests): `samples` cosine-distributed rays per receiver (fixed `seed`)
// cast against every surfel disk (radius disk_factor · sqrt(A/π), front side radiance B/π, back
// side black), misses see the sky; origins offset as in the gather.
absl::StatusOr<std::vector<glm::vec3>> GatherIrradianceMonteCarlo(
    const std::vector<Surfel>& surfels, const std::vector<Receiver>& receivers,
    const GatherOptions& options, int samples, uint32_t seed);

// The most nodes one gather takes: the 27 power floats per node must fit one 128 MiB binding.
inline constexpr uint32_t kMaxGatherNodes = (128u << 20) / (3 * kShCoeffs * 4);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_OCTREE_GATHER_H_
