// Compute-kernel plumbing for the octree build, on top of server/gpu's public API: storage-buffer
// kernels, a recorder that batches dispatches (each followed by a compute barrier) into one
// submission, and the blocked exclusive scan and LSD radix sort built from them.
#ifndef CLOUDGI_SERVER_BAKE_OCTREE_GPU_KERNELS_H_
#define CLOUDGI_SERVER_BAKE_OCTREE_GPU_KERNELS_H_

#include <array>
#include <cstdint>
#include <deque>
#include <initializer_list>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "server/gpu/context.h"
#include "server/gpu/pipeline.h"
#include "server/gpu/resources.h"

namespace cloudgi::octree {

// Matches common.glsl: a blocked kernel's workgroup owns kBlock consecutive elements.
inline constexpr uint32_t kWg = 256;
inline constexpr uint32_t kBlock = 256 * 8;
inline constexpr uint32_t kRadixBits = 4;

inline uint32_t DivUp(uint32_t a, uint32_t b) { return (a + b - 1) / b; }

// A compute pipeline whose set 0 is `buffers` storage buffers at bindings 0..buffers-1.
struct Kernel {
  std::string name;
  uint32_t buffers = 0;
  uint32_t push_bytes = 0;
  gpu::ShaderModule shader;
  gpu::DescriptorSetLayout layout;
  gpu::ComputePipeline pipeline;

  static absl::StatusOr<Kernel> Create(const gpu::Context& ctx, const uint32_t* words,
                                       size_t word_count, absl::string_view name, uint32_t buffers,
                                       uint32_t push_bytes);
};

// Every kernel of the build, created once per BuildOctree.
struct OctreeKernels {
  Kernel keys, scan_local, scan_add, radix_count, radix_scatter, unique, compact, leaf_max,
      leaf_accum, inner;
  static absl::StatusOr<OctreeKernels> Create(const gpu::Context& ctx);
};

// A storage buffer of at least `bytes` (16 minimum: Vulkan forbids empty buffers).
absl::StatusOr<gpu::Buffer> StorageBuffer(const gpu::Context& ctx, uint64_t bytes);

// Collects dispatches and scratch buffers for one submission; the buffers and descriptor sets
// live as long as the recorder.
class Recorder {
 public:
  static absl::StatusOr<Recorder> Create(const gpu::Context& ctx, uint32_t max_dispatches);

  // Queues `kernel` over `groups` workgroups with `buffers` bound in order, then a barrier.
  absl::Status Dispatch(const Kernel& kernel, std::initializer_list<const gpu::Buffer*> buffers,
                        const void* push, uint32_t push_bytes, uint32_t groups);
  // A scratch storage buffer kept alive until the recorder dies.
  absl::StatusOr<const gpu::Buffer*> Scratch(uint64_t bytes);
  // Records everything queued so far into one command buffer, submits it and waits.
  absl::Status Submit(absl::string_view what);

 private:
  struct Op {
    const Kernel* kernel;
    VkDescriptorSet set;
    std::array<uint8_t, 32> push;
    uint32_t push_bytes;
    uint32_t groups;
  };
  const gpu::Context* ctx_ = nullptr;
  uint32_t max_dispatches_ = 0;
  uint32_t allocated_ = 0;
  gpu::DescriptorPool pool_;
  std::vector<Op> ops_;
  std::deque<gpu::Buffer> scratch_;
};

// In-place exclusive prefix sum of n uints (workgroup scans + block totals scanned recursively +
// an add pass).
absl::Status RecordScan(Recorder& rec, const OctreeKernels& k, const gpu::Buffer& data, uint32_t n);

// Stable LSD sort of n (key, value) pairs by the low `key_bits` bits of the keys, 4 bits per pass;
// the result lands back in `keys`/`vals` (an even pass count ping-pongs through scratch).
absl::Status RecordRadixSort(Recorder& rec, const OctreeKernels& k, const gpu::Buffer& keys,
                             const gpu::Buffer& vals, uint32_t n, uint32_t key_bits);

}  // namespace cloudgi::octree

#endif  // CLOUDGI_SERVER_BAKE_OCTREE_GPU_KERNELS_H_
