// The gather's cut per receiver (gather_internal.h, CollectCut): the octree walked depth first,
// children in key order, or with occlusion culling (GatherOptions::occlusion_cull) children
// nearest first.
//
// Occlusion culling keeps, per cell, the depth of the nearest hit among the disks taken so far
// (the same ray–disk test the raster does, on the same world-space rays), and leaves out a disk
// or a whole subtree when every cell's ray that can reach its bounding ball already hits
// something nearer than the ball's nearest point. The raster keeps each cell's nearest hit, so a
// disk left out could never have been it: E is unchanged. Walking nearest first lets the near
// walls' disks hide the far field behind them; a city's receiver sees a few streets, and the
// rest of the world had been rasterised behind them (docs/indirect.md, "Cut").
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <utility>

#include "server/bake/octree/gather_internal.h"

namespace cloudgi::gather {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;
constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr int kBins = kOcclusionBins;
constexpr size_t kBinStride = size_t{kBins} * kBins + 1;
// Cone tests take cells this much (in cosine) outside the cone too, so rounding never leaves
// out a cell whose ray can hit.
constexpr float kConeSlack = 1e-4f;
// A node's aggregate disk has its area (coherent) or the SH estimate of its silhouette (mixed
// normals), no more than its area but for order-2 SH's overshoot: bounded by this × its area.
constexpr float kAreaBound = 2.0f;
constexpr int kMaxCells = 32 * 32;

int BinOf(float x) { return std::clamp(int((x + 1.0f) * (0.5f * kBins)), 0, kBins - 1); }

// One node of a walk: a node that is not culled gives its aggregate, or a leaf its surfels, to
// take(element, node, surfel index), or descends: descend(index, node) walks its children.
template <typename Take, typename Descend>
void WalkNode(const Setup& s, const std::vector<Surfel>& sorted, const Frame& f, uint32_t index,
              Take take, Descend descend) {
  const OctreeNode& node = (*s.nodes)[index];
  NodeAction action = ClassifyNode(node, f, s, sorted);
  if (action == NodeAction::kCull) return;
  // An inner node without children was pruned as one no receiver descends into
  // (PruneForReceivers); should rounding ever disagree, its own disk stands in for its subtree.
  if (action == NodeAction::kDescend && !node.is_leaf() && node.count == 0) {
    action = NodeAction::kAggregate;
  }
  Element e;
  if (action == NodeAction::kAggregate) {
    if (AggregateElement(node, f, s, sorted, &e)) take(e, node, 0);
    return;
  }
  if (node.is_leaf()) {
    for (uint32_t i = node.first; i < node.first + node.count; ++i) {
      if (SurfelElement(sorted[i], f, s, &e)) take(e, node, i);
    }
    return;
  }
  descend(index, node);
}

void DepthFirst(const Setup& s, const std::vector<Surfel>& sorted, uint32_t index, const Frame& f,
                std::vector<Element>* out) {
  WalkNode(
      s, sorted, f, index,
      [out](const Element& e, const OctreeNode&, uint32_t) { out->push_back(e); },
      [&](uint32_t, const OctreeNode& node) {
        for (uint32_t c = node.first; c < node.first + node.count; ++c) {
          DepthFirst(s, sorted, c, f, out);
        }
      });
}

// The nearest-first walk of one receiver.
class NearestFirst {
 public:
  NearestFirst(const Setup& s, const std::vector<Surfel>& sorted, const Frame& f,
               std::vector<Element>* out)
      : s_(s), sorted_(sorted), f_(f), out_(out) {
    dirs_ = &s.dirs[size_t(f.pattern) * size_t(s.cells)];
    start_ = &s.bin_start[size_t(f.pattern) * kBinStride];
    for (int c = 0; c < s.cells; ++c) {
      const glm::vec4& d = dirs_[c];
      rays_[size_t(c)] = f.tangent * d.x + f.bitangent * d.y + f.normal * d.z;  // as the raster's
      depth_[size_t(c)] = kInf;
    }
    for (int b = 0; b < kBins * kBins; ++b)
      bin_far_[size_t(b)] = start_[b + 1] > start_[b] ? kInf : -kInf;
  }

  // Appends the elements in depth-first order (see DepthFirstKey).
  void Run(std::vector<std::pair<uint64_t, uint32_t>>* taken) {
    taken_ = taken;
    taken_->clear();
    first_ = out_->size();
    Visit(0);
    // The raster keeps the earlier of two disks at equal depth (coplanar neighbours overlap, and
    // on an axis-aligned wall their depths are equal to the bit): so the kept disks go in the
    // order the depth-first walk gives them, and every cell sees what it would without culling.
    std::sort(taken_->begin(), taken_->end());
    thread_local std::vector<Element> taken_order;
    taken_order.assign(out_->begin() + ptrdiff_t(first_), out_->end());
    for (size_t k = 0; k < taken_->size(); ++k) {
      (*out_)[first_ + k] = taken_order[(*taken_)[k].second];
    }
  }

 private:
  // Depth first with each node's children nearest first (by their boxes' centres): the
  // receiver's surroundings are taken before what they may hide.
  void Visit(uint32_t index) {
    WalkNode(
        s_, sorted_, f_, index,
        [this](const Element& e, const OctreeNode& node, uint32_t surfel) {
          Take(e, DepthFirstKey(node, surfel));
        },
        [this](uint32_t inner, const OctreeNode& node) { Descend(inner, node); });
  }

  // The whole subtree is left out when the ball of every disk it can give is hidden.
  void Descend(uint32_t index, const OctreeNode& node) {
    const Ball b = SubtreeBall(index);
    if (index != 0 && Hidden(b.centre, b.radius)) return;
    std::array<std::pair<float, uint32_t>, 8> children;  // an inner node has 2..8 (octree.h)
    if (node.count > children.size()) {
      for (uint32_t c = node.first; c < node.first + node.count; ++c) Visit(c);
      return;
    }
    const uint32_t n = node.count;
    for (uint32_t k = 0; k < n; ++k) {
      const OctreeNode& child = (*s_.nodes)[node.first + k];
      const glm::vec3 c = 0.5f * (child.lo + child.hi) - f_.origin;
      children[k] = {glm::dot(c, c), node.first + k};
    }
    std::sort(children.begin(), children.begin() + n);
    for (uint32_t k = 0; k < n; ++k) Visit(children[k].second);
  }

  struct Ball {
    glm::vec3 centre;  // relative to the receiver's origin, m
    float radius;      // m
  };

  // The element's place in the depth-first walk with children in key order: that of its node's
  // first key at the leaf level (the cut's nodes are disjoint subtrees), then of its surfel
  // within a leaf.
  static uint64_t DepthFirstKey(const OctreeNode& node, uint32_t surfel) {
    const uint32_t first_key = node.key << (3 * (kOctreeDepth - node.level));
    return (uint64_t{first_key} << 32) | surfel;
  }

  Ball SubtreeBall(uint32_t index) const {
    const OctreeNode& node = (*s_.nodes)[index];
    return {0.5f * (node.lo + node.hi) - f_.origin, s_.reach[index]};
  }

  glm::vec3 ToFrame(const glm::vec3& v) const {
    return {glm::dot(v, f_.tangent), glm::dot(v, f_.bitangent), glm::dot(v, f_.normal)};
  }

  // Calls visit(c) for every cell c whose ray lies within the cone of unit axis `a` (tangent
  // frame) and half-angle of cosine `cos_a` (and maybe a few just outside), but for those of the
  // bins b that skip(b) says need no look; false as soon as a visit returns false. done(b)
  // follows each bin looked at.
  template <typename Skip, typename Visit, typename Done>
  bool ForEachCellInCone(const glm::vec3& a, float cos_a, Skip skip, Visit visit, Done done) {
    // Over the cap of rays within α of a, w·e for a unit axis e is at most the cap's largest
    // cosine to e and at least minus its largest to −e: the cap's bounding box in (x, y).
    const float sin_a = std::sqrt(std::max(0.0f, 1.0f - cos_a * cos_a));
    const auto span = [&](float ae, int* lo, int* hi) {
      *lo = BinOf(-MaxCosineToCap(-ae, cos_a, sin_a) - 1e-3f);
      *hi = BinOf(MaxCosineToCap(ae, cos_a, sin_a) + 1e-3f);
    };
    int i0, i1, j0, j1;
    span(a.x, &i0, &i1);
    span(a.y, &j0, &j1);
    const float limit = cos_a - kConeSlack;
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        const int b = j * kBins + i;
        if (skip(b)) continue;
        for (uint32_t k = start_[b]; k < start_[b + 1]; ++k) {
          const uint16_t c = s_.bin_cells[k];
          if (glm::dot(glm::vec3(dirs_[c]), a) >= limit && !visit(c)) return false;
        }
        done(b);
      }
    }
    return true;
  }

  // Whether every cell's ray that can reach the ball already hits nearer than its nearest point
  // (or no ray reaches it): nothing in it can be a cell's nearest hit. A bin whose every cell
  // hits nearer needs no look at its cells.
  bool Hidden(const glm::vec3& centre, float radius) {
    const float d2 = glm::dot(centre, centre);
    if (d2 <= radius * radius) return false;
    const float d = std::sqrt(d2);
    const float t_near = d - radius;
    const float cos_a = std::sqrt(std::max(0.0f, 1.0f - radius * radius / d2));
    return ForEachCellInCone(
        ToFrame(centre) / d, cos_a, [&](int b) { return bin_far_[size_t(b)] < t_near; },
        [&](uint16_t c) { return depth_[c] < t_near; }, [](int) {});
  }

  // Keeps the disk unless it is hidden, and rasterises its depth into the cells it may cover.
  void Take(const Element& e, uint64_t order) {
    const float r = std::sqrt(e.r2);
    if (Hidden(e.rel, r)) return;
    taken_->emplace_back(order, uint32_t(out_->size() - first_));
    out_->push_back(e);
    const float d2 = glm::dot(e.rel, e.rel);
    const float d = std::sqrt(d2);
    const float cos_a = d2 > e.r2 ? std::sqrt(std::max(0.0f, 1.0f - e.r2 / d2)) : -1.0f;
    const glm::vec3 axis = d > 0.0f ? ToFrame(e.rel) / d : glm::vec3(0.0f, 0.0f, 1.0f);
    ForEachCellInCone(
        axis, cos_a, [](int) { return false; },
        [&](uint16_t c) {
          glm::vec3 radiance;
          TestDisk(rays_[c], e, &depth_[c], &radiance);
          return true;
        },
        [&](int b) {
          float far = -kInf;
          for (uint32_t k = start_[b]; k < start_[b + 1]; ++k) {
            far = std::max(far, depth_[s_.bin_cells[k]]);
          }
          bin_far_[size_t(b)] = far;
        });
  }

  const Setup& s_;
  const std::vector<Surfel>& sorted_;
  const Frame& f_;
  std::vector<Element>* out_;
  const glm::vec4* dirs_ = nullptr;        // the receiver's pattern's cells, tangent frame
  const uint32_t* start_ = nullptr;        // their bins
  std::array<glm::vec3, kMaxCells> rays_;  // world
  std::array<float, kMaxCells> depth_;     // m along the ray; ∞: nothing taken hits it yet
  // Per bin the farthest of its cells' depths (−∞ for a bin without cells).
  std::array<float, kBins * kBins> bin_far_;
  std::vector<std::pair<uint64_t, uint32_t>>* taken_ = nullptr;  // order key, index from first_
  size_t first_ = 0;                                             // out_'s size before the walk
};

}  // namespace

void BinCells(Setup* s) {
  s->bin_start.assign(size_t(s->patterns) * kBinStride, 0);
  s->bin_cells.assign(size_t(s->patterns) * size_t(s->cells), 0);
  std::vector<int> bin(size_t(s->cells));
  for (int p = 0; p < s->patterns; ++p) {
    const glm::vec4* dirs = &s->dirs[size_t(p) * size_t(s->cells)];
    uint32_t* start = &s->bin_start[size_t(p) * kBinStride];
    for (int c = 0; c < s->cells; ++c) {
      bin[size_t(c)] = BinOf(dirs[c].y) * kBins + BinOf(dirs[c].x);
      ++start[bin[size_t(c)] + 1];
    }
    start[0] = uint32_t(p * s->cells);
    for (size_t b = 1; b < kBinStride; ++b) start[b] += start[b - 1];
    std::vector<uint32_t> fill(start, start + kBinStride - 1);
    for (int c = 0; c < s->cells; ++c) s->bin_cells[fill[size_t(bin[size_t(c)])]++] = uint16_t(c);
  }
}

std::vector<float> SubtreeReach(const Octree& tree, const std::vector<Surfel>& surfels,
                                float disk_factor) {
  std::vector<float> reach(tree.nodes.size(), 0.0f);
  // Children follow their parents (breadth first): bottom-up is back to front.
  for (size_t j = tree.nodes.size(); j-- > 0;) {
    const OctreeNode& node = tree.nodes[j];
    const glm::vec3 centre = 0.5f * (node.lo + node.hi);
    const float own =
        disk_factor * std::sqrt((Coherent(node) ? 1.0f : kAreaBound) * node.area / kPi);
    float r = glm::length(node.mean_position - centre) + own;
    for (uint32_t k = node.first; k < node.first + node.count; ++k) {
      if (node.is_leaf()) {
        const Surfel& sf = surfels[tree.surfel_order[k]];
        r = std::max(r, glm::length(sf.position - centre) + disk_factor * std::sqrt(sf.area / kPi));
      } else {
        const OctreeNode& child = tree.nodes[k];
        r = std::max(r, glm::length(0.5f * (child.lo + child.hi) - centre) + reach[k]);
      }
    }
    reach[j] = r;
  }
  return reach;
}

void CollectCut(const Setup& s, const std::vector<Surfel>& sorted, const Frame& f,
                std::vector<Element>* out) {
  if (s.nodes->empty()) return;
  if (!s.occlusion) {
    DepthFirst(s, sorted, 0, f, out);
    return;
  }
  thread_local std::vector<std::pair<uint64_t, uint32_t>> taken;
  NearestFirst walk(s, sorted, f, out);
  walk.Run(&taken);
}

}  // namespace cloudgi::gather
