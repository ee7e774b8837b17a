// Host-side pieces shared by the CPU reference and the GPU gather (not part of the API). The
// cut rule and the disk test here are mirrored line by line in shaders/octree/gather_round.comp.
#ifndef CLOUDGI_SERVER_BAKE_OCTREE_GATHER_INTERNAL_H_
#define CLOUDGI_SERVER_BAKE_OCTREE_GATHER_INTERNAL_H_

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <glm/glm.hpp>
#include <vector>

#include "absl/status/statusor.h"
#include "server/bake/octree/gather.h"

namespace cloudgi::gather {

inline constexpr int kJitterPatterns = 16;
inline constexpr uint32_t kJitterSeed = 0x6a09e667u;
inline constexpr int kOcclusionBins = 16;  // ~1 cell per bin at 16² cells
// A mixed-normal node within max_solid_angle but above this fraction of it aggregates only when
// it is seen from outside a closed surface (ClassifyNode).
inline constexpr float kIncoherentShrink = 0.125f;
// |mean normal| from which a node counts as a flat patch (its normals within ~25° of the mean).
inline constexpr float kCoherentNormal = 0.9f;

struct Setup {
  int resolution = 0;
  int cells = 0;     // resolution²
  int patterns = 1;  // direction tables (kJitterPatterns with jitter)
  // patterns × cells unit directions in the receiver's tangent frame (x = tangent,
  // y = bitangent, z = normal), cosine-distributed: each cell has weight 1/cells. Within a
  // pattern the cells are in Morton order of their (i, j) (the GPU culls per compact patch).
  std::vector<glm::vec4> dirs;
  float disk_factor = 1.0f;
  float pad = 0.0f;     // the largest surfel disk radius, m: pads node bounds
  float offset = 0.0f;  // origin offset along the normal, m
  float max_solid_angle = 0.0f;
  float min_cosine = 1.0f;  // GatherOptions::min_cosine
  float far_d2 = 0.0f;      // GatherOptions::far_distance², m²; 0 = never
  // GatherOptions::occlusion_cull: per pattern, the cells binned by their ray's (x, y) in the
  // tangent frame on a kOcclusionBins² grid over [-1, 1]² (CSR: bin b of pattern p holds
  // bin_cells[bin_start[p * (kOcclusionBins² + 1) + b] ..
  // bin_start[p * (kOcclusionBins² + 1) + b + 1])), so a cone's cells are found without
  // testing all of them.
  bool occlusion = false;
  std::vector<uint32_t> bin_start;
  std::vector<uint16_t> bin_cells;
  // Per node, m: every disk its subtree can give (its own aggregate included) lies within this
  // distance of its box's centre (SubtreeReach).
  std::vector<float> reach;
  // The tree the gather walks (Octree::nodes, chains already folded): MakeSetup's `tree`, which
  // must outlive the setup.
  const std::vector<OctreeNode>* nodes = nullptr;
  const std::vector<NodeSh>* sh = nullptr;  // Octree::sh of the same tree
};

// A receiver as the gather uses it: offset origin and tangent frame.
struct Frame {
  glm::vec3 origin, normal, tangent, bitangent;
  uint32_t pattern = 0;
};

// One rasterised element, relative to the receiver's origin: a disk of squared radius r2 with
// `normal`, and the radiance (cd/m²) it shows along the rays that hit it.
// Radiance of a surfel seen from behind: black, but negative so a cell knows it hit a back face
// (every real radiance is >= 0); sums take max(radiance, 0).
inline constexpr glm::vec3 kBackRadiance{-1.0f, -1.0f, -1.0f};

struct Element {
  glm::vec3 rel;
  float r2;
  glm::vec3 normal;
  glm::vec3 radiance;
  float plane = 0.0f;  // dot(rel, normal): the disk plane's signed distance, m
};

// Validates the options, receivers and tree/surfel agreement; builds the direction tables.
// The setup refers to `tree`'s nodes.
absl::StatusOr<Setup> MakeSetup(const Octree& tree, const std::vector<Surfel>& surfels,
                                const std::vector<Receiver>& receivers,
                                const GatherOptions& options);

Frame MakeFrame(const Receiver& r, uint32_t index, const Setup& setup);

// Shirley–Chiu concentric map of (u, v) ∈ [0,1]² onto the unit disk, lifted to the hemisphere
// (z = sqrt(1 − x² − y²)): area-preserving, so uniform (u, v) gives cosine-distributed rays.
glm::vec3 ConcentricHemisphere(float u, float v);

enum class NodeAction { kCull, kDescend, kAggregate };
// `sorted` = SortedSurfels (a leaf of one surfel has its SH made from it).
NodeAction ClassifyNode(const OctreeNode& node, const Frame& f, const Setup& s,
                        const std::vector<Surfel>& sorted);

// The node as one SH disk facing the receiver; false when its projected area is not positive.
bool AggregateElement(const OctreeNode& node, const Frame& f, const Setup& s,
                      const std::vector<Surfel>& sorted, Element* e);
// A surfel as a disk; false when its centre is not above the receiver's tangent plane.
bool SurfelElement(const Surfel& surfel, const Frame& f, const Setup& s, Element* e);

// The receiver's cut as elements, appended to `out` in the order both gathers rasterise in (ties
// keep the earlier element): depth first with children in key order, less, with s.occlusion,
// the elements no cell's ray can hit in front of the others (found walking children nearest
// first).
// `sorted` = SortedSurfels.
void CollectCut(const Setup& s, const std::vector<Surfel>& sorted, const Frame& f,
                std::vector<Element>* out);

// Fills s->bin_start and s->bin_cells from s->dirs (Setup::occlusion).
void BinCells(Setup* s);
// Setup::reach for every node of `tree` (built from `surfels`), disks of `disk_factor`.
std::vector<float> SubtreeReach(const Octree& tree, const std::vector<Surfel>& surfels,
                                float disk_factor);

// The largest cosine between a unit direction and the directions of a cap (a cone of half-angle
// α about a unit axis): cos(θ − α) for θ the angle between the two, 1 once θ <= α. Cosines in,
// `cos_a`/`sin_a` those of α.
inline float MaxCosineToCap(float cos_theta, float cos_a, float sin_a) {
  if (cos_theta >= cos_a) return 1.0f;
  return cos_theta * cos_a + std::sqrt(std::max(0.0f, 1.0f - cos_theta * cos_theta)) * sin_a;
}

// The area (m²) of the surfel whose disk radius pads node bounds: GatherOptions::pad_area, or
// the largest surfel's.
float PadArea(const std::vector<Surfel>& surfels, const GatherOptions& options);

// A node whose normals lie within ~25° of their mean: its aggregate is a disk in its plane.
bool Coherent(const OctreeNode& node);

// Ray (origin 0, unit `w`) against the disk: updates `depth`/`radiance` when nearer.
void TestDisk(const glm::vec3& w, const Element& e, float* depth, glm::vec3* radiance);

// The surfels in the tree's sorted order (leaf ranges index it directly): `surfels` itself when
// they already are in it (SortSurfelsLikeTree), else a sorted copy held in `storage`.
const std::vector<Surfel>& SortedSurfels(const Octree& tree, const std::vector<Surfel>& surfels,
                                         std::vector<Surfel>* storage);

}  // namespace cloudgi::gather

#endif  // CLOUDGI_SERVER_BAKE_OCTREE_GATHER_INTERNAL_H_
