// PruneForReceivers and SealCellsForReceivers (gather.h): the cut rule's bound over a box of
// receivers. ClassifyNode descends into a node only when the receiver lies within its padded
// bounding sphere, or when the node's solid angle π R² / d² (never more: the cosine weighting is
// at most 1) reaches the limit that applies to it: max_solid_angle for a flat node or beyond
// far_distance, kIncoherentShrink times that for a node of spread normals nearer. Taking d at its
// least over the box of the receivers' origins bounds every receiver's decision at once.
#include <algorithm>
#include <cmath>
#include <numbers>

#include "common/check.h"
#include "server/bake/octree/gather_internal.h"

namespace cloudgi {
namespace {

// Relative slack on both sides of the bound (m² / m²): the walk computes d² and R² in floats
// from world coordinates of up to a few km, ~1e-6 relative; 1e-3 leaves room for that many times
// over, at the cost of keeping nodes within 0.1 % of the limit.
constexpr double kSlack = 1e-3;

// Squared distance (m²) from p to the box; 0 inside.
double SquaredDistanceToBox(const glm::dvec3& p, const glm::dvec3& lo, const glm::dvec3& hi) {
  const glm::dvec3 d = glm::max(glm::max(lo - p, p - hi), glm::dvec3(0.0));
  return glm::dot(d, d);
}

// Keeps the entries of *v with keep[i], in order; returns each kept entry's new index.
template <typename T>
std::vector<uint32_t> Compact(const std::vector<bool>& keep, std::vector<T>* v) {
  std::vector<uint32_t> index(v->size(), UINT32_MAX);
  uint32_t n = 0;
  for (size_t i = 0; i < v->size(); ++i) {
    if (!keep[i]) continue;
    index[i] = n;
    (*v)[n++] = (*v)[i];
  }
  v->resize(n);
  v->shrink_to_fit();
  return index;
}

// The bound over the receivers' box: MakeSetup's pad (m), the box of MakeFrame's offset origins,
// the cut's limits.
struct ReceiverBox {
  double pad = 0.0;
  glm::dvec3 lo{0.0}, hi{0.0};
  double far_d2 = 0.0;  // m²; 0: never
  double limit = 0.0;   // sr

  // Whether no receiver in the box descends into a node at distance² d2 (m², the least over
  // the box) whose positions lie within `radius` (m) of its centre; `coherent`: a flat node.
  bool Seals(double d2, double radius, bool coherent) const {
    const double r = radius + pad;
    const double r2 = r * r * (1.0 + kSlack);
    d2 *= 1.0 - kSlack;
    if (d2 <= r2) return false;  // some receiver may lie inside its sphere
    const bool full = coherent || (far_d2 > 0.0 && d2 >= far_d2);
    return std::numbers::pi * r2 < limit * (full ? 1.0 : gather::kIncoherentShrink) * d2;
  }
  // The same for a node whose positions lie in [lo, hi] (world m): its bounding sphere, centred
  // on the box, as ClassifyNode takes it.
  bool SealsBox(const glm::dvec3& node_lo, const glm::dvec3& node_hi, bool coherent) const {
    const double d2 = SquaredDistanceToBox(0.5 * (node_lo + node_hi), lo, hi);
    return Seals(d2, 0.5 * glm::length(node_hi - node_lo), coherent);
  }
};

// Fixes options->pad_area at what `surfels` give (PruneForReceivers, gather.h).
ReceiverBox BoxOf(const std::vector<Surfel>& surfels, const std::vector<Receiver>& receivers,
                  GatherOptions* options) {
  ReceiverBox box;
  options->pad_area = gather::PadArea(surfels, *options);
  box.pad = options->disk_factor * std::sqrt(options->pad_area / std::numbers::pi);
  const float offset = options->offset_factor * static_cast<float>(box.pad);
  box.lo = box.hi = glm::dvec3(receivers.empty() ? glm::vec3(0.0f) : receivers[0].position);
  for (const Receiver& r : receivers) {
    const glm::dvec3 o(r.position + r.normal * offset);
    box.lo = glm::min(box.lo, o);
    box.hi = glm::max(box.hi, o);
  }
  box.far_d2 = double(options->far_distance) * options->far_distance;
  box.limit = options->max_solid_angle;
  return box;
}

}  // namespace

CellSealFn SealCellsForReceivers(const std::vector<Surfel>& surfels,
                                 const std::vector<Receiver>& receivers, GatherOptions* options) {
  const ReceiverBox box = BoxOf(surfels, receivers, options);
  if (receivers.empty()) return nullptr;
  // The node's box is the one its sums will have; it counts as flat only where its float sums are
  // sure to make it so, else it is held to the limit of spread normals (unless far).
  return [box](const glm::dvec3& lo, const glm::dvec3& hi, double least_mean_normal) {
    return box.SealsBox(lo, hi, least_mean_normal >= gather::kCoherentNormal);
  };
}

PruneStats PruneForReceivers(Octree* tree, std::vector<Surfel>* surfels,
                             const std::vector<Receiver>& receivers, GatherOptions* options) {
  std::vector<OctreeNode>& nodes = tree->nodes;
  PruneStats stats{nodes.size(), nodes.size(), surfels->size(), surfels->size()};
  const ReceiverBox box = BoxOf(*surfels, receivers, options);
  if (nodes.empty() || receivers.empty()) return stats;
  for (size_t i = 0; i < tree->surfel_order.size(); ++i) {
    CHECK(tree->surfel_order[i] == i);  // SortSurfelsLikeTree first
  }
  // Whether some receiver in the box may descend into the node (ClassifyNode's kDescend).
  const auto may_descend = [&](const OctreeNode& node) {
    return !box.SealsBox(glm::dvec3(node.lo), glm::dvec3(node.hi), gather::Coherent(node));
  };
  // Breadth first: a node is reached when its parent may descend; a reached inner node that no
  // receiver descends into keeps its own sums and loses its children.
  std::vector<uint32_t> new_index(nodes.size(), UINT32_MAX);
  std::vector<bool> open(nodes.size(), false);
  new_index[0] = 0;
  uint32_t kept = 1;
  for (size_t j = 0; j < nodes.size(); ++j) {
    if (new_index[j] == UINT32_MAX) continue;
    const OctreeNode& node = nodes[j];
    if (node.is_leaf() || !may_descend(node)) continue;
    open[j] = true;
    for (uint32_t c = node.first; c < node.first + node.count; ++c) new_index[c] = kept++;
  }
  // The surfels of the kept leaves and the SH of the kept nodes, each compacted in place in
  // index order (leaves and SH need not come in the nodes' order).
  std::vector<bool> keep_surfel(surfels->size(), false), keep_sh(tree->sh.size(), false);
  for (size_t j = 0; j < nodes.size(); ++j) {
    if (new_index[j] == UINT32_MAX) continue;
    const OctreeNode& node = nodes[j];
    if (node.is_leaf()) {
      for (uint32_t i = node.first; i < node.first + node.count; ++i) keep_surfel[i] = true;
    }
    if (node.sh != kSurfelSh) keep_sh[node.sh] = true;
  }
  const std::vector<uint32_t> surfel_index = Compact(keep_surfel, surfels);
  const std::vector<uint32_t> sh_index = Compact(keep_sh, &tree->sh);
  if (!tree->surfel_keys.empty()) Compact(keep_surfel, &tree->surfel_keys);
  tree->surfel_order.resize(surfels->size());
  tree->surfel_order.shrink_to_fit();
  // new_index grows with j and never exceeds it, so each node lands on one already read.
  for (size_t j = 0; j < nodes.size(); ++j) {
    if (new_index[j] == UINT32_MAX) continue;
    OctreeNode node = nodes[j];
    if (node.is_leaf()) {
      node.first = surfel_index[node.first];
    } else if (open[j]) {
      node.first = new_index[node.first];
    } else {
      node.first = 0, node.count = 0;  // pruned: no receiver's cut descends into it
    }
    if (node.sh != kSurfelSh) node.sh = sh_index[node.sh];
    nodes[new_index[j]] = node;
  }
  nodes.resize(kept);
  nodes.shrink_to_fit();
  stats.nodes_after = kept;
  stats.surfels_after = surfels->size();
  return stats;
}

}  // namespace cloudgi
