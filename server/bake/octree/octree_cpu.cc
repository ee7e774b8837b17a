// Input checks, Morton keys and the CPU reference builder (same layout and summation order as
// the GPU shaders in shaders/octree/).
#include <algorithm>
#include <cmath>
#include <numeric>

#include "absl/strings/str_cat.h"
#include "common/check.h"
#include "common/status_macros.h"
#include "server/bake/octree/octree.h"
#include "server/bake/octree/octree_internal.h"

namespace cloudgi {
namespace {

bool Finite(const glm::vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

std::string Vec(const glm::vec3& v) { return absl::StrCat("(", v.x, ", ", v.y, ", ", v.z, ")"); }

// Leaf: sums over the surfels in sorted order; the weighted sums become means at the end.
void AggregateLeaf(const std::vector<Surfel>& surfels, const std::vector<uint32_t>& order,
                   OctreeNode* node, NodeSh* sh) {
  glm::vec3 wpos(0.0f), wnrm(0.0f);
  node->lo = glm::vec3(INFINITY);
  node->hi = glm::vec3(-INFINITY);
  std::array<float, kShCoeffs> a;
  std::array<float, 3 * kShCoeffs> p;
  for (uint32_t i = node->first; i < node->first + node->count; ++i) {
    const Surfel& s = surfels[order[i]];
    node->area += s.area;
    node->lo = glm::min(node->lo, s.position);
    node->hi = glm::max(node->hi, s.position);
    wpos += s.area * s.position;
    wnrm += s.area * s.normal;
    SurfelSh(s.normal, s.area, s.radiosity, &a, &p);
    for (int k = 0; k < kShCoeffs; ++k) sh->area[k] += a[k];
    for (int k = 0; k < 3 * kShCoeffs; ++k) sh->power[k] += p[k];
  }
  FinishMeans(wpos, wnrm, node);
}

void AggregateInner(const std::vector<OctreeNode>& nodes, const std::vector<NodeSh>& below,
                    OctreeNode* node, NodeSh* sh) {
  glm::vec3 wpos(0.0f), wnrm(0.0f);
  node->lo = glm::vec3(INFINITY);
  node->hi = glm::vec3(-INFINITY);
  for (uint32_t c = node->first; c < node->first + node->count; ++c) {
    const OctreeNode& child = nodes[c];
    node->area += child.area;
    node->lo = glm::min(node->lo, child.lo);
    node->hi = glm::max(node->hi, child.hi);
    wpos += child.area * child.mean_position;
    wnrm += child.area * child.mean_normal;
    for (int k = 0; k < kShCoeffs; ++k) sh->area[k] += below[c].area[k];
    for (int k = 0; k < 3 * kShCoeffs; ++k) sh->power[k] += below[c].power[k];
  }
  FinishMeans(wpos, wnrm, node);
}

// Position k of `items` takes the item at order[k] (a permutation), in place cycle by cycle.
template <typename T>
void PermuteInPlace(const std::vector<uint32_t>& order, std::vector<T>* items) {
  std::vector<bool> placed(order.size(), false);
  for (size_t start = 0; start < order.size(); ++start) {
    if (placed[start]) continue;
    const T held = (*items)[start];
    size_t k = start;
    while (order[k] != start) {
      (*items)[k] = (*items)[order[k]];
      placed[k] = true;
      k = order[k];
    }
    (*items)[k] = held;
    placed[k] = true;
  }
}

}  // namespace

void FinishMeans(const glm::vec3& wpos, const glm::vec3& wnrm, OctreeNode* node) {
  if (node->area > 0.0f) {
    node->mean_position = wpos / node->area;
    node->mean_normal = wnrm / node->area;
  } else {
    node->mean_position = 0.5f * (node->lo + node->hi);
    node->mean_normal = glm::vec3(0.0f);
  }
}

uint32_t MortonEncode(uint32_t x, uint32_t y, uint32_t z) {
  auto spread = [](uint32_t v) {  // 10 bits -> every third bit
    v &= 0x3ffu;
    v = (v | (v << 16)) & 0x030000ffu;
    v = (v | (v << 8)) & 0x0300f00fu;
    v = (v | (v << 4)) & 0x030c30c3u;
    v = (v | (v << 2)) & 0x09249249u;
    return v;
  };
  return spread(x) | (spread(y) << 1) | (spread(z) << 2);
}

float MortonScale(const Bounds& bounds) {
  const glm::vec3 ext = bounds.hi - bounds.lo;
  const float side = std::max(ext.x, std::max(ext.y, ext.z));
  return side > 0.0f ? 1024.0f / side : 0.0f;
}

uint32_t MortonKeyOf(const glm::vec3& p, const Bounds& bounds) {
  const float scale = MortonScale(bounds);
  uint32_t cell[3];
  for (int a = 0; a < 3; ++a) {
    // The same two float operations as octree_keys.comp, so CPU and GPU keys agree exactly.
    const float t = std::floor((p[a] - bounds.lo[a]) * scale);
    cell[a] = static_cast<uint32_t>(std::clamp(t, 0.0f, 1023.0f));
  }
  return MortonEncode(cell[0], cell[1], cell[2]);
}

absl::Status ValidateOctreeInput(const std::vector<Surfel>& surfels, const Bounds& bounds) {
  if (!Finite(bounds.lo) || !Finite(bounds.hi) || bounds.lo.x > bounds.hi.x ||
      bounds.lo.y > bounds.hi.y || bounds.lo.z > bounds.hi.z) {
    return absl::InvalidArgumentError(absl::StrCat("octree bounds ", Vec(bounds.lo), " .. ",
                                                   Vec(bounds.hi), " are not a finite box"));
  }
  if (surfels.size() > kMaxOctreeSurfels) {
    return absl::ResourceExhaustedError(absl::StrCat("octree of ", surfels.size(),
                                                     " surfels: at most ", kMaxOctreeSurfels,
                                                     " per build (split the tile)"));
  }
  const glm::vec3 slack = 1e-5f * (bounds.hi - bounds.lo) + glm::vec3(1e-6f);
  for (size_t i = 0; i < surfels.size(); ++i) {
    const Surfel& s = surfels[i];
    const std::string who = absl::StrCat("surfel ", i);
    if (!Finite(s.position) || !Finite(s.normal) || !std::isfinite(s.area) ||
        !Finite(s.radiosity)) {
      return absl::InvalidArgumentError(absl::StrCat(who,
                                                     ": non-finite position, normal, area "
                                                     "or radiosity"));
    }
    if (s.area < 0.0f) {
      return absl::InvalidArgumentError(absl::StrCat(who, ": negative area ", s.area));
    }
    if (std::abs(glm::length(s.normal) - 1.0f) > 1e-3f) {
      return absl::InvalidArgumentError(
          absl::StrCat(who, ": normal ", Vec(s.normal), " is not unit length"));
    }
    if (glm::any(glm::lessThan(s.position, bounds.lo - slack)) ||
        glm::any(glm::greaterThan(s.position, bounds.hi + slack))) {
      return absl::InvalidArgumentError(
          absl::StrCat(who, ": position ", Vec(s.position), " is outside the octree bounds"));
    }
  }
  return absl::OkStatus();
}

void FoldedTree::Reserve(size_t leaves) {
  // The leaves come first: the kept inner nodes, each with 2+ children, are fewer than them.
  kept_.reserve(2 * leaves);
  // Inner nodes are fewer than the leaves, and leaves of one surfel keep no SH: in a tile,
  // about a third of the nodes keep SH.
  sh_.reserve(leaves);
  standing_[kOctreeDepth].reserve(leaves);
}

void FoldedTree::Add(const OctreeNode& node, const NodeSh& sh) {
  std::vector<uint32_t>& standing = standing_[node.level];
  const std::vector<uint8_t>& fates = fates_[node.level];
  // Nodes of a level come in index order, so this is the node's index in its level.
  const uint8_t fate = fates.empty() ? uint8_t{kLive} : fates[standing.size()];
  if (fate == kDead) {  // below a sealed node: no parent reads its entry
    standing.push_back(UINT32_MAX);
    return;
  }
  if (!node.is_leaf() && node.count == 1) {  // the cell holds what its one child holds
    standing.push_back(standing_[node.level + 1][node.first]);
    return;
  }
  standing.push_back(static_cast<uint32_t>(kept_.size()));
  kept_.push_back(node);
  if (node.is_leaf() && node.count == 1) {
    kept_.back().sh = kSurfelSh;
    return;
  }
  kept_.back().sh = static_cast<uint32_t>(sh_.size());
  sh_.push_back(sh);
  if (node.is_leaf()) return;
  if (fate == kSealed) {  // its children were never held
    kept_.back().first = 0;
    kept_.back().count = 0;
    return;
  }
  kept_.back().first = static_cast<uint32_t>(children_.size());
  const std::vector<uint32_t>& below = standing_[node.level + 1];
  for (uint32_t c = node.first; c < node.first + node.count; ++c) children_.push_back(below[c]);
}

void FoldedTree::AddLevel(const std::vector<OctreeNode>& level, const std::vector<NodeSh>& sh) {
  for (size_t j = 0; j < level.size(); ++j) Add(level[j], sh[j]);
}

absl::Status FoldedTree::Finish(Octree* tree) {
  tree->nodes.clear();
  tree->sh.clear();
  if (kept_.empty()) return absl::OkStatus();
  if (standing_[0].size() != 1) {
    return absl::InternalError(absl::StrCat("octree build: ", standing_[0].size(), " roots"));
  }
  // Breadth first: order[k] is the kept_ node that goes to position k; first[k] its first
  // child's position.
  std::vector<uint32_t> order, first(kept_.size(), 0);
  order.reserve(kept_.size());
  order.push_back(standing_[0][0]);
  for (size_t k = 0; k < order.size(); ++k) {
    const OctreeNode& node = kept_[order[k]];
    if (node.is_leaf()) continue;
    first[k] = static_cast<uint32_t>(order.size());
    for (uint32_t c = node.first; c < node.first + node.count; ++c) {
      order.push_back(children_[c]);
    }
  }
  if (order.size() != kept_.size()) {
    return absl::InternalError(
        absl::StrCat("octree build: ", kept_.size() - order.size(), " nodes not under the root"));
  }
  PermuteInPlace(order, &kept_);  // a copy would fault in the tree's size again
  // The SH follow the nodes' order too, so that the tree does not depend on the order the nodes
  // came in (a level whole or window by window).
  std::vector<uint32_t> sh_order;
  sh_order.reserve(sh_.size());
  for (size_t k = 0; k < kept_.size(); ++k) {
    if (!kept_[k].is_leaf()) kept_[k].first = first[k];
    if (kept_[k].sh == kSurfelSh) continue;
    sh_order.push_back(kept_[k].sh);
    kept_[k].sh = static_cast<uint32_t>(sh_order.size() - 1);
  }
  PermuteInPlace(sh_order, &sh_);
  tree->nodes.swap(kept_);
  tree->sh.swap(sh_);
  children_.clear(), kept_.clear(), sh_.clear();
  for (std::vector<uint32_t>& s : standing_) s.clear();
  return absl::OkStatus();
}

NodeSh SurfelNodeSh(const Surfel& surfel) {
  NodeSh sh;
  SurfelSh(surfel.normal, surfel.area, surfel.radiosity, &sh.area, &sh.power);
  return sh;
}

NodeSh Octree::ShOf(size_t j, const std::vector<Surfel>& surfels) const {
  const OctreeNode& node = nodes[j];
  return node.sh == kSurfelSh ? SurfelNodeSh(surfels[surfel_order[node.first]]) : sh[node.sh];
}

void SortSurfelsLikeTree(Octree* tree, std::vector<Surfel>* surfels) {
  std::vector<uint32_t>& order = tree->surfel_order;
  CHECK(order.size() == surfels->size());
  PermuteInPlace(order, surfels);
  std::iota(order.begin(), order.end(), 0u);
}

absl::StatusOr<Octree> BuildOctreeCpu(const std::vector<Surfel>& surfels, const Bounds& bounds) {
  if (absl::Status s = ValidateOctreeInput(surfels, bounds); !s.ok()) return s;
  const uint32_t n = static_cast<uint32_t>(surfels.size());
  std::vector<uint32_t> keys(n), order(n);
  for (uint32_t i = 0; i < n; ++i) keys[i] = MortonKeyOf(surfels[i].position, bounds);
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(),
                   [&](uint32_t a, uint32_t b) { return keys[a] < keys[b]; });
  std::vector<uint32_t> sorted(n);
  for (uint32_t i = 0; i < n; ++i) sorted[i] = keys[order[i]];

  // Level by level, leaves up: unique the (shifted) keys of the level below; `first` indexes the
  // level below (for leaves: sorted surfels).
  std::vector<std::vector<OctreeNode>> levels(kOctreeLevels);
  std::vector<uint32_t> below = sorted;
  for (int level = kOctreeDepth; level >= 0 && n > 0; --level) {
    const int shift = level == kOctreeDepth ? 0 : 3;
    std::vector<OctreeNode>& out = levels[level];
    for (uint32_t i = 0; i < below.size(); ++i) {
      const uint32_t key = below[i] >> shift;
      if (i == 0 || key != (below[i - 1] >> shift)) {
        OctreeNode node;
        node.key = key;
        node.level = static_cast<uint32_t>(level);
        node.first = i;
        out.push_back(node);
      }
    }
    for (size_t j = 0; j < out.size(); ++j) {
      const uint32_t end = j + 1 < out.size() ? out[j + 1].first : uint32_t(below.size());
      out[j].count = end - out[j].first;
    }
    below.clear();
    for (const OctreeNode& node : out) below.push_back(node.key);
  }
  std::vector<std::vector<NodeSh>> sh(kOctreeLevels);
  for (int level = 0; level < kOctreeLevels; ++level) sh[level].resize(levels[level].size());
  for (size_t j = 0; j < levels[kOctreeDepth].size(); ++j) {
    AggregateLeaf(surfels, order, &levels[kOctreeDepth][j], &sh[kOctreeDepth][j]);
  }
  for (int level = kOctreeDepth - 1; level >= 0; --level) {
    for (size_t j = 0; j < levels[level].size(); ++j) {
      AggregateInner(levels[level + 1], sh[level + 1], &levels[level][j], &sh[level][j]);
    }
  }
  FoldedTree folded;
  folded.Reserve(levels[kOctreeDepth].size());
  for (int level = kOctreeDepth; level >= 0; --level) folded.AddLevel(levels[level], sh[level]);
  Octree tree;
  tree.bounds = bounds;
  RETURN_IF_ERROR(folded.Finish(&tree));
  tree.surfel_order = std::move(order);
  tree.surfel_keys = std::move(sorted);
  return tree;
}

}  // namespace cloudgi
