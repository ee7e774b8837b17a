// GatherIrradiance on the GPU (docs/indirect.md, "Gather"): receivers in batches; per batch the
// host collects every receiver's cut (gather::CollectCut, the CPU reference's code: the cut is
// ~1 % of the work and serial per receiver, a poor fit for lavapipe's SIMD lanes), uploads the
// elements, and one submission records the raster rounds of gather_round.comp (each tests the
// next bounded slice of every cut against the receiver's cells) and gather_resolve.comp.
#include <algorithm>
#include <cstring>
#include <functional>
#include <limits>
#include <thread>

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
constexpr uint32_t kChunk = 256;
// Receivers per batch. Their cells (16 bytes each, 256 per receiver at 16²) and their cuts'
// elements are a tile's largest buffers: 1,024 held ~7 MiB at the 1 km² city's gathers, and
// 512 gather as fast (bench_tiles, docs/tiles.md "Not yet").
constexpr uint32_t kBatch = 512;
// Ray–disk tests per invocation per round (cells it owns × elements): lavapipe cuts every
// invocation's loops at 65,535 iterations.
constexpr uint32_t kTestsPerRound = 32768;
// Elements of one batch, 3 vec4 each: 16 MiB, well within one 128 MiB storage binding. A batch
// ends at the first receiver whose cut does not fit, so this bounds the gather's memory whatever
// the cuts' sizes (kBatch receivers of ~1,600-element cuts, as the 1 km² city's coarse gather
// has, would take ~80 MB).
constexpr size_t kMaxBatchElements = (size_t{16} << 20) / (3 * sizeof(glm::vec4));
// The share of kMaxBatchElements a batch asks for, at the mean cut size so far: one receiver's
// cut may be twice the mean, and a thread's share overflowing ends the batch early.
constexpr double kBatchFill = 0.7;
// Receivers of the first batch, before any cut size is known: their cuts fit kMaxBatchElements
// up to ~2,700 disks each.
constexpr uint32_t kFirstBatch = 128;

struct GpuFrame {
  glm::vec4 origin, normal, tangent, bitangent;
};
static_assert(sizeof(GpuFrame) == 64);

struct Kernels {
  Kernel round, resolve;

  static absl::StatusOr<Kernels> Create(const gpu::Context& ctx) {
    Kernels k;
    ASSIGN_OR_RETURN(
        k.round, Kernel::Create(ctx, spv::kSpv_gather_round_comp, spv::kSpv_gather_round_comp_words,
                                "gather_round.comp", 5, 12));
    ASSIGN_OR_RETURN(k.resolve, Kernel::Create(ctx, spv::kSpv_gather_resolve_comp,
                                               spv::kSpv_gather_resolve_comp_words,
                                               "gather_resolve.comp", 3, 20));
    return k;
  }
};

// One thread's share of a batch: consecutive receivers [begin, end) whose cuts it writes into
// its own region [base, base + capacity) of the element buffer (in elements).
struct Part {
  uint32_t begin = 0, end = 0;
  size_t base = 0, capacity = 0, used = 0;
  std::vector<glm::uvec2> ranges;  // per receiver: first element, count
  uint32_t full_at = 0;            // the first receiver whose cut did not fit, else end
};

// Buffers reused by every batch (sized for kBatch receivers), so batches after the first
// neither allocate nor fault in fresh pages.
struct BatchBuffers {
  gpu::Buffer frames, ranges, elements, cells, out;
};

// The element buffer is made once at kMaxBatchElements (host memory on lavapipe: only the pages
// a batch writes become resident) and reused by every batch.
absl::Status EnsureElements(const gpu::Context& ctx, BatchBuffers* bb) {
  if (bb->elements.handle() != VK_NULL_HANDLE) return absl::OkStatus();
  ASSIGN_OR_RETURN(bb->elements, StorageBuffer(ctx, kMaxBatchElements * 3 * sizeof(glm::vec4)));
  return absl::OkStatus();
}

// A batch of receivers [begin, end): their frames and cuts, written straight into the buffers
// (element k of receiver begin + i's cut is elements[3 * (ranges[i].x + k) ..]).
struct Batch {
  uint32_t begin = 0, end = 0, max_count = 0;
  size_t elements = 0;  // in all its receivers' cuts
};

// Threads write disjoint ranges of the persistently mapped element buffer.
void CollectPart(const gather::Setup& s, const std::vector<Surfel>& sorted,
                 const std::vector<Receiver>& receivers, gpu::Buffer* elements, Part* part) {
  std::vector<gather::Element> cut;
  std::vector<glm::vec4> packed;
  part->full_at = part->end;
  for (uint32_t r = part->begin; r < part->end; ++r) {
    cut.clear();
    gather::CollectCut(s, sorted, gather::MakeFrame(receivers[r], r, s), &cut);
    if (part->used + cut.size() > part->capacity) {
      part->full_at = r;
      return;
    }
    packed.clear();
    for (const gather::Element& e : cut) {
      packed.push_back(glm::vec4(e.rel, e.r2));
      packed.push_back(glm::vec4(e.normal, e.plane));
      packed.push_back(glm::vec4(e.radiance, 0.0f));
    }
    const size_t first = part->base + part->used;
    if (!cut.empty()) {
      elements->Upload(packed.data(), packed.size() * sizeof(glm::vec4),
                       first * 3 * sizeof(glm::vec4));
    }
    part->ranges.push_back(glm::uvec2(uint32_t(first), uint32_t(cut.size())));
    part->used += cut.size();
  }
}

GpuFrame ToGpu(const gather::Frame& f) {
  float pattern_bits = 0.0f;
  std::memcpy(&pattern_bits, &f.pattern, 4);
  return {glm::vec4(f.origin, pattern_bits), glm::vec4(f.normal, 0.0f), glm::vec4(f.tangent, 0.0f),
          glm::vec4(f.bitangent, 0.0f)};
}

// Receivers [begin, begin + n) split over `threads` threads, each with an equal share of the
// element binding.
std::vector<Part> CollectParts(const gather::Setup& s, const std::vector<Surfel>& sorted,
                               const std::vector<Receiver>& receivers, uint32_t begin, uint32_t n,
                               uint32_t threads, gpu::Buffer* elements) {
  std::vector<Part> parts(threads);
  for (uint32_t p = 0; p < threads; ++p) {
    parts[p].begin = begin + uint32_t(uint64_t{n} * p / threads);
    parts[p].end = begin + uint32_t(uint64_t{n} * (p + 1) / threads);
    parts[p].base = kMaxBatchElements * p / threads;
    parts[p].capacity = kMaxBatchElements * (p + 1) / threads - parts[p].base;
  }
  std::vector<std::thread> pool;
  for (uint32_t p = 1; p < threads; ++p) {
    pool.emplace_back(CollectPart, std::cref(s), std::cref(sorted), std::cref(receivers), elements,
                      &parts[p]);
  }
  CollectPart(s, sorted, receivers, elements, &parts[0]);
  for (std::thread& t : pool) t.join();
  return parts;
}

// Collects the cuts of up to `most` receivers from `begin` on (on every core: lavapipe idles
// meanwhile), as many as fit kMaxBatchElements.
absl::StatusOr<Batch> CollectBatch(const gpu::Context& ctx, const gather::Setup& s,
                                   const std::vector<Surfel>& sorted,
                                   const std::vector<Receiver>& receivers, uint32_t begin,
                                   uint32_t most, BatchBuffers* bb) {
  RETURN_IF_ERROR(EnsureElements(ctx, bb));
  const uint32_t n = std::min<uint32_t>(most, uint32_t(receivers.size()) - begin);
  const uint32_t threads = std::clamp(std::thread::hardware_concurrency(), 1u, std::min(8u, n));
  std::vector<Part> parts = CollectParts(s, sorted, receivers, begin, n, threads, &bb->elements);
  if (parts[0].full_at == begin && threads > 1) {  // retry it alone, with the whole binding
    parts = CollectParts(s, sorted, receivers, begin, 1, 1, &bb->elements);
  }
  if (parts[0].full_at == begin) {
    return absl::ResourceExhaustedError(
        absl::StrCat("gather: receiver ", begin, "'s cut has more than ", kMaxBatchElements,
                     " disks, more than fit one storage binding; raise max_solid_angle"));
  }
  // The batch ends at the first receiver whose cut did not fit its thread's region (the next
  // batch starts there).
  Batch b;
  b.begin = b.end = begin;
  std::vector<GpuFrame> frames;
  std::vector<glm::uvec2> ranges;
  for (const Part& part : parts) {
    for (uint32_t i = 0; part.begin + i < part.full_at; ++i, ++b.end) {
      frames.push_back(ToGpu(gather::MakeFrame(receivers[b.end], b.end, s)));
      ranges.push_back(part.ranges[i]);
      b.max_count = std::max(b.max_count, part.ranges[i].y);
      b.elements += part.ranges[i].y;
    }
    if (part.full_at < part.end) break;
  }
  bb->frames.Upload(frames.data(), frames.size() * sizeof(GpuFrame));
  bb->ranges.Upload(ranges.data(), ranges.size() * sizeof(glm::uvec2));
  return b;
}

// Rasterises a batch's cuts (all rounds and the resolve in one submission) into `out`.
absl::Status RasterBatch(const gpu::Context& ctx, const Kernels& k, const gpu::Buffer& dirs,
                         const Batch& b, const gather::Setup& s, const GatherOptions& options,
                         BatchBuffers* bb, std::vector<glm::vec3>* out,
                         std::vector<float>* back_fraction) {
  const uint32_t n = b.end - b.begin;
  const uint32_t cells = uint32_t(s.cells);
  // Elements per receiver per round: a multiple of the shared-memory chunk.
  const uint32_t budget = std::max(kChunk, kTestsPerRound / (cells / kWg) / kChunk * kChunk);
  const uint32_t rounds = octree::DivUp(b.max_count, budget);
  ASSIGN_OR_RETURN(Recorder rec, Recorder::Create(ctx, rounds + 1));
  for (uint32_t i = 0; i < rounds; ++i) {
    const struct { uint32_t cells, first, budget; } push{cells, i * budget, budget};
    RETURN_IF_ERROR(rec.Dispatch(k.round,
                                 {&bb->elements, &bb->ranges, &bb->frames, &dirs, &bb->cells},
                                 &push, sizeof(push), n));
  }
  struct {
    glm::vec3 sky;
    uint32_t cells, receivers;
  } rpush{options.sky_radiance, cells, n};
  static_assert(sizeof(rpush) == 20);
  RETURN_IF_ERROR(rec.Dispatch(k.resolve, {&bb->cells, &bb->ranges, &bb->out}, &rpush,
                               sizeof(rpush), octree::DivUp(n, kWg)));
  RETURN_IF_ERROR(rec.Submit("gather"));
  std::vector<glm::vec4> e(n);
  bb->out.Download(e.data(), e.size() * sizeof(glm::vec4));
  for (uint32_t i = 0; i < n; ++i) {
    (*out)[b.begin + i] = glm::vec3(e[i]);
    if (back_fraction) (*back_fraction)[b.begin + i] = e[i].w;
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::vector<glm::vec3>> GatherIrradiance(const gpu::Context& ctx, const Octree& tree,
                                                        const std::vector<Surfel>& surfels,
                                                        const std::vector<Receiver>& receivers,
                                                        const GatherOptions& options,
                                                        std::vector<float>* back_fraction) {
  ASSIGN_OR_RETURN(const gather::Setup s, gather::MakeSetup(tree, surfels, receivers, options));
  std::vector<glm::vec3> out(receivers.size());
  if (back_fraction) back_fraction->assign(receivers.size(), 0.0f);
  if (receivers.empty()) return out;
  ASSIGN_OR_RETURN(const Kernels* kernels,
                   ctx.Cached<Kernels>("gather", [&] { return Kernels::Create(ctx); }));
  const Kernels& k = *kernels;
  ASSIGN_OR_RETURN(gpu::Buffer dirs, StorageBuffer(ctx, s.dirs.size() * sizeof(glm::vec4)));
  dirs.Upload(s.dirs.data(), s.dirs.size() * sizeof(glm::vec4));
  std::vector<Surfel> storage;
  const std::vector<Surfel>& sorted = gather::SortedSurfels(tree, surfels, &storage);
  const size_t batch = std::min<size_t>(kBatch, receivers.size());
  BatchBuffers bb;
  ASSIGN_OR_RETURN(bb.frames, StorageBuffer(ctx, batch * sizeof(GpuFrame)));
  ASSIGN_OR_RETURN(bb.ranges, StorageBuffer(ctx, batch * sizeof(glm::uvec2)));
  ASSIGN_OR_RETURN(bb.cells, StorageBuffer(ctx, batch * s.cells * sizeof(glm::vec4)));
  ASSIGN_OR_RETURN(bb.out, StorageBuffer(ctx, batch * sizeof(glm::vec4)));
  size_t gathered = 0, elements = 0;  // receivers batched so far and their cuts' elements
  for (uint32_t begin = 0; begin < receivers.size();) {
    // A batch stops at the first thread whose share overflows, and the later threads' cuts are
    // collected again in the next batch: so ask for as many receivers as the cuts so far say
    // fit, with room for the spread of cut sizes.
    uint32_t most = kFirstBatch;
    if (gathered > 0 && elements > 0) {
      most = uint32_t(std::clamp<double>(
          kBatchFill * double(kMaxBatchElements) * double(gathered) / double(elements), 1.0,
          double(kBatch)));
    }
    ASSIGN_OR_RETURN(const Batch b, CollectBatch(ctx, s, sorted, receivers, begin, most, &bb));
    gathered += b.end - b.begin;
    elements += b.elements;
    RETURN_IF_ERROR(RasterBatch(ctx, k, dirs, b, s, options, &bb, &out, back_fraction));
    begin = b.end;
  }
  return out;
}

}  // namespace cloudgi
