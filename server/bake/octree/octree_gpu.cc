// BuildOctree on the GPU (docs/indirect.md): one submission for keys + radix sort + the leaf
// level's unique/compact, one per parent level (its node count sizes the next), then the node
// aggregation level by level from the leaves up, each level read back and folded (FoldedTree)
// as soon as the level above is summed.
#include <algorithm>

#include "absl/strings/str_cat.h"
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
  gpu::Buffer nodes, sh_area, sh_power;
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

absl::Status AllocateNodes(const gpu::Context& ctx, Level* level) {
  ASSIGN_OR_RETURN(level->nodes, StorageBuffer(ctx, uint64_t{level->count} * sizeof(GpuNode)));
  ASSIGN_OR_RETURN(level->sh_area, StorageBuffer(ctx, uint64_t{level->count} * kShCoeffs * 4));
  ASSIGN_OR_RETURN(level->sh_power, StorageBuffer(ctx, uint64_t{level->count} * 3 * kShCoeffs * 4));
  return absl::OkStatus();
}

// Hands one level's nodes to `folded` (inner `first` indices level-local), read back a slice
// at a time.
void ReadLevel(const Level& level, FoldedTree* folded) {
  constexpr uint32_t kSlice = 1024;
  std::vector<GpuNode> gpu(kSlice);
  std::vector<float> area(kSlice * kShCoeffs), power(kSlice * 27);
  folded->BeginLevel(level.count);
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

// Aggregates the leaves (in chunks of kLeafChunk surfels), then each inner level from the one
// below, one submission per level: a level is read back into `folded` and its buffers freed
// once the level above holds its sums, so the device holds two levels' nodes at a time, not all
// of them (~4 nodes per surfel in a sparse cloud).
absl::Status AggregateAndRead(const gpu::Context& ctx, const octree::OctreeKernels& k,
                              const gpu::Buffer& surfels, const gpu::Buffer& order,
                              uint32_t max_leaf, std::vector<Level>& levels, FoldedTree* folded) {
  Level& leaves = levels[kOctreeDepth];
  RETURN_IF_ERROR(AllocateNodes(ctx, &leaves));
  const uint32_t chunks = std::max(1u, DivUp(max_leaf, kLeafChunk));
  {
    ASSIGN_OR_RETURN(Recorder rec, Recorder::Create(ctx, chunks));
    for (uint32_t c = 0; c < chunks; ++c) {
      const uint32_t push[5] = {leaves.count, c * kLeafChunk, kLeafChunk, c + 1 == chunks ? 1u : 0u,
                                uint32_t(kOctreeDepth)};
      RETURN_IF_ERROR(rec.Dispatch(k.leaf_accum,
                                   {&surfels, &order, &leaves.keys, &leaves.first, &leaves.nodes,
                                    &leaves.sh_area, &leaves.sh_power},
                                   push, 20, DivUp(leaves.count, 64)));
    }
    RETURN_IF_ERROR(rec.Submit("octree leaf aggregation"));
  }
  for (int l = kOctreeDepth - 1; l >= 0; --l) {
    Level& c = levels[l + 1];
    Level& p = levels[l];
    RETURN_IF_ERROR(AllocateNodes(ctx, &p));
    ASSIGN_OR_RETURN(Recorder rec, Recorder::Create(ctx, 1));
    const uint32_t push[2] = {p.count, uint32_t(l)};
    RETURN_IF_ERROR(rec.Dispatch(
        k.inner,
        {&p.keys, &p.first, &c.nodes, &c.sh_area, &c.sh_power, &p.nodes, &p.sh_area, &p.sh_power},
        push, 8, DivUp(p.count, 64)));
    RETURN_IF_ERROR(rec.Submit(absl::StrCat("octree level ", l, " aggregation")));
    ReadLevel(c, folded);
    c = Level{};
  }
  ReadLevel(levels[0], folded);
  levels[0] = Level{};
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<Octree> BuildOctree(const gpu::Context& ctx, const std::vector<Surfel>& surfels,
                                   const Bounds& bounds) {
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
  FoldedTree folded;
  RETURN_IF_ERROR(AggregateAndRead(ctx, k, surfel_buf, order, ReadMeta(meta, 1), levels, &folded));
  Octree tree;
  tree.bounds = bounds;
  RETURN_IF_ERROR(folded.Finish(&tree));
  tree.surfel_order.resize(n);
  tree.surfel_keys.resize(n);
  order.Download(tree.surfel_order.data(), uint64_t{n} * 4);
  keys.Download(tree.surfel_keys.data(), uint64_t{n} * 4);
  return tree;
}

}  // namespace cloudgi
