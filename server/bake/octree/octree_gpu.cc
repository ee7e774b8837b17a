// BuildOctree on the GPU (docs/indirect.md): one submission for keys + radix sort + the leaf
// level's unique/compact, one per parent level (its node count sizes the next), then the node
// aggregation from the leaves up, the lowest levels a window of cells at a time, each level (or
// window of it) read back and folded (FoldedTree) as soon as the level above is summed.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "common/check.h"
#include "common/status_macros.h"
#include "server/bake/octree/gpu_kernels.h"
#include "server/bake/octree/octree.h"
#include "server/bake/octree/octree_internal.h"

namespace cloudgi {
namespace {

using octree::DivUp;
using octree::Recorder;
using octree::StorageBuffer;

// std430 mirrors of common.glsl.
struct GpuSurfel {
  glm::vec4 pos_area, normal, radiosity;
};
static_assert(sizeof(GpuSurfel) == 48);
struct GpuNode {
  glm::vec4 lo_area, hi, mean_pos, mean_nrm;
  glm::uvec4 info;
};
static_assert(sizeof(GpuNode) == 80);

// Surfels per leaf per aggregation dispatch: each costs ~37 loop iterations (SH bands and
// channels), so 256 keeps an invocation near 10k of lavapipe's 65,535.
constexpr uint32_t kLeafChunk = 256;
constexpr uint32_t kMaxDispatches = 256;

struct Level {
  uint32_t count = 0;
  gpu::Buffer keys;   // unique keys of the level, sorted
  gpu::Buffer first;  // count + 1 entries: first child (leaves: sorted surfel), then sentinel
};

// Queues unique + scan + compact of `n` sorted keys shifted by `shift` into `out`.
absl::Status RecordUnique(Recorder& rec, const octree::OctreeKernels& k, const gpu::Context& ctx,
                          const gpu::Buffer& keys, uint32_t n, uint32_t shift,
                          const gpu::Buffer& meta, Level* out) {
  ASSIGN_OR_RETURN(out->keys, StorageBuffer(ctx, uint64_t{n} * 4));
  ASSIGN_OR_RETURN(out->first, StorageBuffer(ctx, (uint64_t{n} + 1) * 4));
  ASSIGN_OR_RETURN(const gpu::Buffer* pos, rec.Scratch(uint64_t{n} * 4));
  const uint32_t push[2] = {n, shift};
  RETURN_IF_ERROR(rec.Dispatch(k.unique, {&keys, pos}, push, 8, DivUp(n, octree::kWg)));
  RETURN_IF_ERROR(octree::RecordScan(rec, k, *pos, n));
  return rec.Dispatch(k.compact, {&keys, pos, &out->keys, &out->first, &meta}, push, 8,
                      DivUp(n, octree::kWg));
}

uint32_t ReadMeta(const gpu::Buffer& meta, int index) {
  uint32_t v = 0;
  meta.Download(&v, 4, uint64_t(index) * 4);
  return v;
}

// A level's nodes and SH on the device: all of it (a level at or above kWindowLevel) or a
// window of it.
struct NodeBuffers {
  uint32_t count = 0;
  gpu::Buffer nodes, sh_area, sh_power;
};

absl::Status AllocateNodes(const gpu::Context& ctx, uint32_t count, NodeBuffers* out) {
  out->count = count;
  ASSIGN_OR_RETURN(out->nodes, StorageBuffer(ctx, uint64_t{count} * sizeof(GpuNode)));
  ASSIGN_OR_RETURN(out->sh_area, StorageBuffer(ctx, uint64_t{count} * kShCoeffs * 4));
  ASSIGN_OR_RETURN(out->sh_power, StorageBuffer(ctx, uint64_t{count} * 3 * kShCoeffs * 4));
  return absl::OkStatus();
}

// Hands the nodes in `level` to `folded` (inner `first` indices level-local), read back a slice
// at a time.
void ReadNodes(const NodeBuffers& level, FoldedTree* folded) {
  constexpr uint32_t kSlice = 1024;
  std::vector<GpuNode> gpu(kSlice);
  std::vector<float> area(kSlice * kShCoeffs), power(kSlice * 27);
  for (uint32_t begin = 0; begin < level.count; begin += kSlice) {
    const uint32_t n = std::min(kSlice, level.count - begin);
    level.nodes.Download(gpu.data(), n * sizeof(GpuNode), uint64_t{begin} * sizeof(GpuNode));
    level.sh_area.Download(area.data(), n * kShCoeffs * 4, uint64_t{begin} * kShCoeffs * 4);
    level.sh_power.Download(power.data(), n * 27 * 4, uint64_t{begin} * 27 * 4);
    for (uint32_t j = 0; j < n; ++j) {
      OctreeNode node;
      const GpuNode& g = gpu[j];
      node.key = g.info.x;
      node.level = g.info.y;
      node.first = g.info.z;
      node.count = g.info.w;
      node.area = g.lo_area.w;
      node.lo = glm::vec3(g.lo_area);
      node.hi = glm::vec3(g.hi);
      node.mean_position = glm::vec3(g.mean_pos);
      node.mean_normal = glm::vec3(g.mean_nrm);
      NodeSh sh;
      std::copy_n(area.begin() + size_t{j} * kShCoeffs, kShCoeffs, sh.area.begin());
      std::copy_n(power.begin() + size_t{j} * 27, 27, sh.power.begin());
      folded->Add(node, sh);
    }
  }
}

// Levels below this one are aggregated a window at a time: a run of its cells, each of which
// holds at most 8^4 = 4096 leaves, and everything under them. In a sparse cloud (a tile's far
// field) each of the lowest levels has nearly a node per surfel, and holding two of them whole
// with their SH (224 bytes a node) was the largest part of a build (docs/indirect.md). Windows
// of 1,024 leaves (a cell with more is a window of its own) rather than 4,096: the 1 km² city's
// octree stage, its tiles' peak, 150.3 → 149.3 MiB for +0.3 s of its 3 s.
constexpr int kWindowLevel = kOctreeDepth - 4;
constexpr uint32_t kDefaultWindowLeaves = 1024;
uint32_t window_leaves = kDefaultWindowLeaves;  // SetOctreeWindowLeavesForTesting

// Where one window lies in each level: nodes [lo[l], hi[l]).
struct Window {
  std::array<uint32_t, kOctreeLevels> lo{}, hi{};
};

// Windows over the cells of kWindowLevel, each as many whole cells as fit `window_leaves`
// leaves (at least one). `first[l]` is level l's `first` (indices into level l + 1).
std::vector<Window> Windows(const std::vector<std::vector<uint32_t>>& first, uint32_t cells) {
  const auto descend = [&](uint32_t lo, uint32_t hi, Window* w) {
    w->lo[kWindowLevel] = lo, w->hi[kWindowLevel] = hi;
    for (int l = kWindowLevel; l < kOctreeDepth; ++l) {
      w->lo[l + 1] = first[l][w->lo[l]];
      w->hi[l + 1] = first[l][w->hi[l]];
    }
  };
  std::vector<Window> out;
  for (uint32_t lo = 0; lo < cells;) {
    uint32_t hi = lo + 1;
    Window w;
    descend(lo, hi, &w);
    for (Window wider; hi < cells; ++hi) {
      descend(lo, hi + 1, &wider);
      if (wider.hi[kOctreeDepth] - wider.lo[kOctreeDepth] > window_leaves) break;
      w = wider;
    }
    out.push_back(w);
    lo = hi;
  }
  return out;
}

// Sums `count` nodes of level `l` from `base` on, written from index base − out_base of `into`,
// from their children in `child` (its first node being child_base of level l + 1); then reads
// `child` back into `folded`.
absl::Status SumLevel(const gpu::Context& ctx, const octree::OctreeKernels& k, const Level& level,
                      int l, uint32_t count, uint32_t base, uint32_t out_base, uint32_t child_base,
                      const NodeBuffers& child, const NodeBuffers& into, FoldedTree* folded) {
  ASSIGN_OR_RETURN(Recorder rec, Recorder::Create(ctx, 1));
  const uint32_t push[5] = {count, uint32_t(l), base, out_base, child_base};
  RETURN_IF_ERROR(rec.Dispatch(k.inner,
                               {&level.keys, &level.first, &child.nodes, &child.sh_area,
                                &child.sh_power, &into.nodes, &into.sh_area, &into.sh_power},
                               push, 20, DivUp(count, 64)));
  RETURN_IF_ERROR(rec.Submit(absl::StrCat("octree level ", l, " aggregation")));
  ReadNodes(child, folded);
  return absl::OkStatus();
}

// Aggregates one window's leaves (in chunks of kLeafChunk surfels) and its inner levels below
// kWindowLevel, writing its kWindowLevel nodes into `top` (that level whole). Each level is read
// back into `folded` and freed once the level above holds its sums.
absl::Status AggregateWindow(const gpu::Context& ctx, const octree::OctreeKernels& k,
                             const gpu::Buffer& surfels, const gpu::Buffer& order,
                             uint32_t max_leaf, const std::vector<Level>& levels, const Window& w,
                             NodeBuffers* top, FoldedTree* folded) {
  static_assert(kWindowLevel < kOctreeDepth);
  NodeBuffers child;
  const uint32_t leaves = w.hi[kOctreeDepth] - w.lo[kOctreeDepth];
  RETURN_IF_ERROR(AllocateNodes(ctx, leaves, &child));
  const Level& leaf = levels[kOctreeDepth];
  const uint32_t chunks = std::max(1u, DivUp(max_leaf, kLeafChunk));
  {
    ASSIGN_OR_RETURN(Recorder rec, Recorder::Create(ctx, chunks));
    for (uint32_t c = 0; c < chunks; ++c) {
      const uint32_t push[6] = {leaves,
                                c * kLeafChunk,
                                kLeafChunk,
                                c + 1 == chunks ? 1u : 0u,
                                uint32_t(kOctreeDepth),
                                w.lo[kOctreeDepth]};
      RETURN_IF_ERROR(rec.Dispatch(k.leaf_accum,
                                   {&surfels, &order, &leaf.keys, &leaf.first, &child.nodes,
                                    &child.sh_area, &child.sh_power},
                                   push, 24, DivUp(leaves, 64)));
    }
    RETURN_IF_ERROR(rec.Submit("octree leaf aggregation"));
  }
  for (int l = kOctreeDepth - 1; l >= kWindowLevel; --l) {
    NodeBuffers parent;
    const uint32_t count = w.hi[l] - w.lo[l];
    NodeBuffers* into = l == kWindowLevel ? top : &parent;
    if (into == &parent) RETURN_IF_ERROR(AllocateNodes(ctx, count, &parent));
    RETURN_IF_ERROR(SumLevel(ctx, k, levels[l], l, count, w.lo[l], into == top ? 0u : w.lo[l],
                             w.lo[l + 1], child, *into, folded));
    child = std::move(parent);
  }
  return absl::OkStatus();
}

// The leaves and the levels below kWindowLevel window by window, then each level above from the
// one below, one submission per level: a level is read back into `folded` and freed once the
// level above holds its sums.
absl::Status AggregateAndRead(const gpu::Context& ctx, const octree::OctreeKernels& k,
                              const gpu::Buffer& surfels, const gpu::Buffer& order,
                              uint32_t max_leaf, const std::vector<Level>& levels,
                              FoldedTree* folded) {
  std::vector<std::vector<uint32_t>> first(kOctreeLevels);
  for (int l = kWindowLevel; l < kOctreeDepth; ++l) {
    first[l].resize(size_t{levels[l].count} + 1);
    levels[l].first.Download(first[l].data(), first[l].size() * 4);
  }
  folded->Reserve(levels[kOctreeDepth].count);
  NodeBuffers child;
  RETURN_IF_ERROR(AllocateNodes(ctx, levels[kWindowLevel].count, &child));
  for (const Window& w : Windows(first, levels[kWindowLevel].count)) {
    RETURN_IF_ERROR(AggregateWindow(ctx, k, surfels, order, max_leaf, levels, w, &child, folded));
  }
  for (int l = kWindowLevel - 1; l >= 0; --l) {
    NodeBuffers parent;
    RETURN_IF_ERROR(AllocateNodes(ctx, levels[l].count, &parent));
    RETURN_IF_ERROR(
        SumLevel(ctx, k, levels[l], l, levels[l].count, 0, 0, 0, child, parent, folded));
    child = std::move(parent);
  }
  ReadNodes(child, folded);
  return absl::OkStatus();
}

// Each node's fate (FoldedTree::Fate) from the root down: a node under a sealed node of two or
// more children is never held; a sealed node, and the single-child chain under it, keep their
// sums and no children. `seal` is asked about a node's own box, the least and greatest of its
// surfels' positions (what the aggregation takes too: min and max, exact in any order), and the
// least its mean normal can be, so that it can apply the pruning's own test rather than bound it
// over the node's cell, whose cube is wider than a sparse far-field node and whose normals could
// be any.
// Its surfels are a run of the sorted ones (`sorted_keys`, leaf keys ascending; `order`, their
// indices into `surfels`). Reads each level's keys and `first` back, two levels at a time.
std::array<std::vector<uint8_t>, kOctreeLevels> CellFates(const std::vector<Level>& levels,
                                                          const std::vector<Surfel>& surfels,
                                                          const std::vector<uint32_t>& sorted_keys,
                                                          const std::vector<uint32_t>& order,
                                                          const CellSealFn& seal) {
  std::array<std::vector<uint8_t>, kOctreeLevels> fates;
  if (!seal) return fates;
  const auto seals = [&](uint32_t key, int level) {
    const int shift = 3 * (kOctreeDepth - level);
    const uint64_t lo_key = uint64_t{key} << shift, hi_key = uint64_t{key + 1} << shift;
    const auto begin = std::lower_bound(sorted_keys.begin(), sorted_keys.end(), lo_key,
                                        [](uint32_t k, uint64_t v) { return k < v; });
    const auto end = std::lower_bound(begin, sorted_keys.end(), hi_key,
                                      [](uint32_t k, uint64_t v) { return k < v; });
    CHECK(begin != end);  // every node holds a surfel
    glm::vec3 lo(std::numeric_limits<float>::infinity()), hi = -lo;
    glm::dvec3 normal(0.0);
    double area = 0.0;
    for (auto i = begin; i != end; ++i) {
      const Surfel& s = surfels[order[static_cast<size_t>(i - sorted_keys.begin())]];
      lo = glm::min(lo, s.position);
      hi = glm::max(hi, s.position);
      normal += double{s.area} * glm::dvec3(s.normal);
      area += s.area;
    }
    // |Σ A n| / Σ A in double, less what the float sums can move it: the leaf sums its surfels in
    // turn, each adding a rounding (2^-24 relative to Σ A) to each sum and its components, and
    // each level above adds a few; 1e-3 more for the rest.
    const double slack = 1e-3 + 4.0 * std::ldexp(1.0, -24) * static_cast<double>(end - begin);
    return seal(glm::dvec3(lo), glm::dvec3(hi),
                area > 0.0 ? std::max(0.0, glm::length(normal) / area - slack) : 0.0);
  };
  fates[0] = {seals(0, 0) ? FoldedTree::kSealed : FoldedTree::kLive};
  std::vector<uint32_t> first, keys;
  for (int l = 0; l < kOctreeDepth; ++l) {
    const uint32_t count = levels[l].count, below = levels[l + 1].count;
    first.resize(size_t{count} + 1);
    levels[l].first.Download(first.data(), first.size() * 4);
    keys.resize(below);
    levels[l + 1].keys.Download(keys.data(), size_t{below} * 4);
    std::vector<uint8_t>& out = fates[l + 1];
    out.assign(below, FoldedTree::kDead);
    for (uint32_t i = 0; i < count; ++i) {
      const uint8_t fate = fates[l][i];
      const uint32_t children = first[i + 1] - first[i];
      for (uint32_t c = first[i]; c < first[i + 1]; ++c) {
        if (fate == FoldedTree::kDead || (fate == FoldedTree::kSealed && children > 1)) continue;
        if (fate == FoldedTree::kSealed) {  // the chain: the same node as its parent
          out[c] = FoldedTree::kSealed;
          continue;
        }
        out[c] = seals(keys[c], l + 1) ? FoldedTree::kSealed : FoldedTree::kLive;
      }
    }
  }
  return fates;
}

}  // namespace

void SetOctreeWindowLeavesForTesting(uint32_t leaves) {
  window_leaves = leaves > 0 ? leaves : kDefaultWindowLeaves;
}

absl::StatusOr<Octree> BuildOctree(const gpu::Context& ctx, const std::vector<Surfel>& surfels,
                                   const Bounds& bounds, const CellSealFn& seal) {
  RETURN_IF_ERROR(ValidateOctreeInput(surfels, bounds));
  const uint32_t n = static_cast<uint32_t>(surfels.size());
  if (n == 0) return Octree{bounds, {}, {}, {}};
  ASSIGN_OR_RETURN(const octree::OctreeKernels* kernels,
                   ctx.Cached<octree::OctreeKernels>(
                       "octree build", [&] { return octree::OctreeKernels::Create(ctx); }));
  const octree::OctreeKernels& k = *kernels;

  ASSIGN_OR_RETURN(gpu::Buffer surfel_buf, StorageBuffer(ctx, uint64_t{n} * sizeof(GpuSurfel)));
  {  // the packed copy only while it uploads: the build's peak comes later (48 B a surfel)
    std::vector<GpuSurfel> packed(n);
    for (uint32_t i = 0; i < n; ++i) {
      const Surfel& s = surfels[i];
      packed[i] = {glm::vec4(s.position, s.area), glm::vec4(s.normal, 0.0f),
                   glm::vec4(s.radiosity, 0.0f)};
    }
    surfel_buf.Upload(packed.data(), packed.size() * sizeof(GpuSurfel));
  }
  ASSIGN_OR_RETURN(gpu::Buffer keys, StorageBuffer(ctx, uint64_t{n} * 4));
  ASSIGN_OR_RETURN(gpu::Buffer order, StorageBuffer(ctx, uint64_t{n} * 4));
  ASSIGN_OR_RETURN(gpu::Buffer meta, StorageBuffer(ctx, 16));
  const uint32_t zero[4] = {0, 0, 0, 0};
  meta.Upload(zero, sizeof(zero));

  std::vector<Level> levels(kOctreeLevels);
  {
    ASSIGN_OR_RETURN(Recorder rec, Recorder::Create(ctx, kMaxDispatches));
    struct {
      float lo[3];
      float scale;
      uint32_t n;
    } push{{bounds.lo.x, bounds.lo.y, bounds.lo.z}, MortonScale(bounds), n};
    RETURN_IF_ERROR(rec.Dispatch(k.keys, {&surfel_buf, &keys, &order}, &push, sizeof(push),
                                 DivUp(n, octree::kWg)));
    RETURN_IF_ERROR(octree::RecordRadixSort(rec, k, keys, order, n, 3 * kOctreeDepth));
    RETURN_IF_ERROR(RecordUnique(rec, k, ctx, keys, n, 0, meta, &levels[kOctreeDepth]));
    RETURN_IF_ERROR(rec.Submit("octree keys, sort and leaves"));
    levels[kOctreeDepth].count = ReadMeta(meta, 0);
  }
  for (int l = kOctreeDepth - 1; l >= 0; --l) {
    ASSIGN_OR_RETURN(Recorder rec, Recorder::Create(ctx, kMaxDispatches));
    const Level& below = levels[l + 1];
    if (l == kOctreeDepth - 1) {  // the largest leaf, to split leaf aggregation
      RETURN_IF_ERROR(rec.Dispatch(k.leaf_max, {&below.first, &meta}, &below.count, 4,
                                   DivUp(below.count, octree::kWg)));
    }
    RETURN_IF_ERROR(RecordUnique(rec, k, ctx, below.keys, below.count, 3, meta, &levels[l]));
    RETURN_IF_ERROR(rec.Submit(absl::StrCat("octree level ", l)));
    levels[l].count = ReadMeta(meta, 0);
  }
  if (levels[0].count != 1) {
    return absl::InternalError(absl::StrCat("octree build: ", levels[0].count, " roots"));
  }
  Octree tree;
  tree.bounds = bounds;
  tree.surfel_order.resize(n);
  tree.surfel_keys.resize(n);
  order.Download(tree.surfel_order.data(), uint64_t{n} * 4);
  keys.Download(tree.surfel_keys.data(), uint64_t{n} * 4);
  FoldedTree folded;
  folded.SetFates(CellFates(levels, surfels, tree.surfel_keys, tree.surfel_order, seal));
  RETURN_IF_ERROR(AggregateAndRead(ctx, k, surfel_buf, order, ReadMeta(meta, 1), levels, &folded));
  RETURN_IF_ERROR(folded.Finish(&tree));
  return tree;
}

}  // namespace cloudgi
