// GatherIrradiance on the GPU (docs/indirect.md, "Gather"): receivers in batches; per batch,
// rounds of gather_round.comp (each resumes every receiver's traversal from its saved stack and
// rasterises the next ≤ 512 disks of its cut) until every stack is empty, then
// gather_resolve.comp sums the cells. The host checks the stacks after every few rounds.
#include <algorithm>
#include <cstring>
#include <limits>

#include "absl/strings/str_cat.h"
#include "cloudgi_octree_shaders.h"
#include "common/status_macros.h"
#include "server/bake/octree/gather.h"
#include "server/bake/octree/gather_internal.h"
#include "server/bake/octree/gpu_kernels.h"

namespace cloudgi {
namespace {

using octree::Kernel;
using octree::Recorder;
using octree::StorageBuffer;

// Mirrors common.glsl.
constexpr uint32_t kWg = 64;
constexpr uint32_t kStack = 96;
constexpr uint32_t kStateWords = 1 + 2 * kStack;
constexpr uint32_t kFresh = 0xffffffffu;
constexpr uint32_t kBatch = 1024;
constexpr uint32_t kRoundsPerSubmit = 4;
constexpr uint32_t kMaxRounds = 1u << 16;

struct GpuNode {
  glm::vec4 lo_area, hi, mean_pos, mean_nrm;
  glm::uvec4 info;
};
struct GpuSurfel {
  glm::vec4 pos_area, normal, radiosity;
};
struct GpuFrame {
  glm::vec4 origin, normal, tangent, bitangent;
};
static_assert(sizeof(GpuNode) == 80 && sizeof(GpuSurfel) == 48 && sizeof(GpuFrame) == 64);

struct TreeBuffers {
  gpu::Buffer nodes, sh_area, sh_power, surfels, dirs;
};

absl::StatusOr<TreeBuffers> UploadTree(const gpu::Context& ctx, const Octree& tree,
                                       const std::vector<Surfel>& sorted, const gather::Setup& s) {
  const size_t n = tree.nodes.size();
  std::vector<GpuNode> nodes(n);
  std::vector<float> area(n * kShCoeffs), power(n * 3 * kShCoeffs);
  for (size_t j = 0; j < n; ++j) {
    const OctreeNode& o = tree.nodes[j];
    nodes[j] = {glm::vec4(o.lo, o.area), glm::vec4(o.hi, 0.0f), glm::vec4(o.mean_position, 0.0f),
                glm::vec4(o.mean_normal, 0.0f), glm::uvec4(o.key, o.level, o.first, o.count)};
    std::copy(o.sh_area.begin(), o.sh_area.end(), area.begin() + j * kShCoeffs);
    std::copy(o.sh_power.begin(), o.sh_power.end(), power.begin() + j * 3 * kShCoeffs);
  }
  std::vector<GpuSurfel> surfels(sorted.size());
  for (size_t i = 0; i < sorted.size(); ++i) {
    surfels[i] = {glm::vec4(sorted[i].position, sorted[i].area), glm::vec4(sorted[i].normal, 0.0f),
                  glm::vec4(sorted[i].radiosity, 0.0f)};
  }
  TreeBuffers b;
  ASSIGN_OR_RETURN(b.nodes, StorageBuffer(ctx, n * sizeof(GpuNode)));
  ASSIGN_OR_RETURN(b.sh_area, StorageBuffer(ctx, area.size() * 4));
  ASSIGN_OR_RETURN(b.sh_power, StorageBuffer(ctx, power.size() * 4));
  ASSIGN_OR_RETURN(b.surfels, StorageBuffer(ctx, surfels.size() * sizeof(GpuSurfel)));
  ASSIGN_OR_RETURN(b.dirs, StorageBuffer(ctx, s.dirs.size() * sizeof(glm::vec4)));
  b.nodes.Upload(nodes.data(), nodes.size() * sizeof(GpuNode));
  b.sh_area.Upload(area.data(), area.size() * 4);
  b.sh_power.Upload(power.data(), power.size() * 4);
  b.surfels.Upload(surfels.data(), surfels.size() * sizeof(GpuSurfel));
  b.dirs.Upload(s.dirs.data(), s.dirs.size() * sizeof(glm::vec4));
  return b;
}

struct Kernels {
  Kernel round, resolve;
};

// One batch of receivers [begin, end): rounds until every stack is empty, then the resolve.
absl::Status GatherBatch(const gpu::Context& ctx, const Kernels& k, const TreeBuffers& tb,
                         bool empty_tree, const std::vector<Receiver>& receivers, uint32_t begin,
                         uint32_t end, const gather::Setup& s, const GatherOptions& options,
                         std::vector<glm::vec3>* out) {
  const uint32_t n = end - begin;
  const uint32_t cells = uint32_t(s.cells);
  std::vector<GpuFrame> frames(n);
  for (uint32_t i = 0; i < n; ++i) {
    const gather::Frame f = gather::MakeFrame(receivers[begin + i], begin + i, s);
    float pattern_bits = 0.0f;
    std::memcpy(&pattern_bits, &f.pattern, 4);
    frames[i] = {glm::vec4(f.origin, pattern_bits), glm::vec4(f.normal, 0.0f),
                 glm::vec4(f.tangent, 0.0f), glm::vec4(f.bitangent, 0.0f)};
  }
  std::vector<uint32_t> state(size_t{n} * kStateWords, 0);
  if (!empty_tree) {
    for (uint32_t i = 0; i < n; ++i) {
      state[size_t{i} * kStateWords] = 1;  // the root, not yet classified
      state[size_t{i} * kStateWords + 1] = 0;
      state[size_t{i} * kStateWords + 2] = kFresh;
    }
  }
  const std::vector<glm::vec4> cleared(size_t{n} * cells,
                                       glm::vec4(0, 0, 0, std::numeric_limits<float>::infinity()));
  ASSIGN_OR_RETURN(gpu::Buffer frame_buf, StorageBuffer(ctx, frames.size() * sizeof(GpuFrame)));
  ASSIGN_OR_RETURN(gpu::Buffer state_buf, StorageBuffer(ctx, state.size() * 4));
  ASSIGN_OR_RETURN(gpu::Buffer cell_buf, StorageBuffer(ctx, cleared.size() * sizeof(glm::vec4)));
  ASSIGN_OR_RETURN(gpu::Buffer out_buf, StorageBuffer(ctx, size_t{n} * sizeof(glm::vec4)));
  frame_buf.Upload(frames.data(), frames.size() * sizeof(GpuFrame));
  state_buf.Upload(state.data(), state.size() * 4);
  cell_buf.Upload(cleared.data(), cleared.size() * sizeof(glm::vec4));

  struct {
    float pad, max_solid_angle, disk_factor;
    uint32_t cells;
  } push{s.pad, s.max_solid_angle, s.disk_factor, cells};
  bool active = !empty_tree;
  for (uint32_t rounds = 0; active; rounds += kRoundsPerSubmit) {
    if (rounds >= kMaxRounds) {
      return absl::InternalError(absl::StrCat("gather: receivers ", begin, "..", end - 1,
                                              " still traversing after ", rounds, " rounds"));
    }
    ASSIGN_OR_RETURN(Recorder rec, Recorder::Create(ctx, kRoundsPerSubmit));
    for (uint32_t i = 0; i < kRoundsPerSubmit; ++i) {
      RETURN_IF_ERROR(rec.Dispatch(k.round,
                                   {&tb.nodes, &tb.sh_area, &tb.sh_power, &tb.surfels, &frame_buf,
                                    &tb.dirs, &state_buf, &cell_buf},
                                   &push, sizeof(push), n));
    }
    RETURN_IF_ERROR(rec.Submit("gather rounds"));
    state_buf.Download(state.data(), state.size() * 4);
    active = false;
    for (uint32_t i = 0; i < n && !active; ++i) active = state[size_t{i} * kStateWords] != 0;
  }
  struct {
    glm::vec3 sky;
    uint32_t cells, receivers;
  } rpush{options.sky_radiance, cells, n};
  static_assert(sizeof(rpush) == 20);
  ASSIGN_OR_RETURN(Recorder rec, Recorder::Create(ctx, 1));
  RETURN_IF_ERROR(
      rec.Dispatch(k.resolve, {&cell_buf, &out_buf}, &rpush, sizeof(rpush), octree::DivUp(n, kWg)));
  RETURN_IF_ERROR(rec.Submit("gather resolve"));
  std::vector<glm::vec4> e(n);
  out_buf.Download(e.data(), e.size() * sizeof(glm::vec4));
  for (uint32_t i = 0; i < n; ++i) (*out)[begin + i] = glm::vec3(e[i]);
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::vector<glm::vec3>> GatherIrradiance(const gpu::Context& ctx, const Octree& tree,
                                                        const std::vector<Surfel>& surfels,
                                                        const std::vector<Receiver>& receivers,
                                                        const GatherOptions& options) {
  ASSIGN_OR_RETURN(const gather::Setup s, gather::MakeSetup(tree, surfels, receivers, options));
  std::vector<glm::vec3> out(receivers.size());
  if (receivers.empty()) return out;
  Kernels k;
  ASSIGN_OR_RETURN(
      k.round, Kernel::Create(ctx, spv::kSpv_gather_round_comp, spv::kSpv_gather_round_comp_words,
                              "gather_round.comp", 8, 16));
  ASSIGN_OR_RETURN(
      k.resolve, Kernel::Create(ctx, spv::kSpv_gather_resolve_comp,
                                spv::kSpv_gather_resolve_comp_words, "gather_resolve.comp", 2, 20));
  ASSIGN_OR_RETURN(const TreeBuffers tb,
                   UploadTree(ctx, tree, gather::SortedSurfels(tree, surfels), s));
  const uint32_t count = uint32_t(receivers.size());
  for (uint32_t begin = 0; begin < count; begin += kBatch) {
    RETURN_IF_ERROR(GatherBatch(ctx, k, tb, tree.nodes.empty(), receivers, begin,
                                std::min(count, begin + kBatch), s, options, &out));
  }
  return out;
}

}  // namespace cloudgi
