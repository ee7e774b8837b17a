#include "server/bake/octree/gpu_kernels.h"

#include <cstring>
#include <utility>

#include "absl/strings/str_cat.h"
#include "cloudgi_octree_shaders.h"
#include "common/check.h"
#include "common/status_macros.h"
#include "server/gpu/commands.h"

namespace cloudgi::octree {

absl::StatusOr<Kernel> Kernel::Create(const gpu::Context& ctx, const uint32_t* words,
                                      size_t word_count, absl::string_view name, uint32_t buffers,
                                      uint32_t push_bytes) {
  Kernel k;
  k.name = std::string(name);
  k.buffers = buffers;
  k.push_bytes = push_bytes;
  ASSIGN_OR_RETURN(k.shader, gpu::ShaderModule::Create(ctx, words, word_count, name));
  std::vector<VkDescriptorSetLayoutBinding> bindings;
  for (uint32_t b = 0; b < buffers; ++b) {
    bindings.push_back(
        {b, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr});
  }
  ASSIGN_OR_RETURN(k.layout, gpu::DescriptorSetLayout::Create(ctx, bindings));
  ASSIGN_OR_RETURN(k.pipeline,
                   gpu::ComputePipeline::Create(ctx, k.shader, {k.layout.handle()}, push_bytes));
  return k;
}

absl::StatusOr<OctreeKernels> OctreeKernels::Create(const gpu::Context& ctx) {
  OctreeKernels k;
#define CLOUDGI_OCTREE_KERNEL(field, file, buffers, push)                                      \
  ASSIGN_OR_RETURN(k.field,                                                                    \
                   Kernel::Create(ctx, spv::kSpv_##file##_comp, spv::kSpv_##file##_comp_words, \
                                  #file ".comp", buffers, push))
  CLOUDGI_OCTREE_KERNEL(keys, octree_keys, 3, 20);
  CLOUDGI_OCTREE_KERNEL(scan_local, octree_scan_local, 2, 4);
  CLOUDGI_OCTREE_KERNEL(scan_add, octree_scan_add, 2, 4);
  CLOUDGI_OCTREE_KERNEL(radix_count, octree_radix_count, 2, 12);
  CLOUDGI_OCTREE_KERNEL(radix_scatter, octree_radix_scatter, 5, 12);
  CLOUDGI_OCTREE_KERNEL(unique, octree_unique, 2, 8);
  CLOUDGI_OCTREE_KERNEL(compact, octree_compact, 5, 8);
  CLOUDGI_OCTREE_KERNEL(leaf_max, octree_leaf_max, 2, 4);
  CLOUDGI_OCTREE_KERNEL(leaf_accum, octree_leaf_accum, 7, 24);
  CLOUDGI_OCTREE_KERNEL(inner, octree_inner, 8, 20);
#undef CLOUDGI_OCTREE_KERNEL
  return k;
}

absl::StatusOr<gpu::Buffer> StorageBuffer(const gpu::Context& ctx, uint64_t bytes) {
  return gpu::Buffer::Create(ctx, std::max<uint64_t>(bytes, 16),
                             VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
}

absl::StatusOr<Recorder> Recorder::Create(const gpu::Context& ctx, uint32_t max_dispatches) {
  Recorder rec;
  rec.ctx_ = &ctx;
  rec.max_dispatches_ = max_dispatches;
  ASSIGN_OR_RETURN(rec.pool_, gpu::DescriptorPool::Create(
                                  ctx, max_dispatches,
                                  {{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 8 * max_dispatches}}));
  return rec;
}

absl::Status Recorder::Dispatch(const Kernel& kernel,
                                std::initializer_list<const gpu::Buffer*> buffers, const void* push,
                                uint32_t push_bytes, uint32_t groups) {
  CHECK(buffers.size() == kernel.buffers);
  CHECK(push_bytes == kernel.push_bytes && push_bytes <= 32);
  if (groups == 0) return absl::OkStatus();
  if (groups > 65535) {
    return absl::ResourceExhaustedError(
        absl::StrCat(kernel.name, ": ", groups, " workgroups exceed the dispatch limit"));
  }
  if (allocated_ == max_dispatches_) {
    return absl::InternalError(absl::StrCat(kernel.name, ": more than ", max_dispatches_,
                                            " dispatches in one octree submission"));
  }
  ASSIGN_OR_RETURN(VkDescriptorSet set, pool_.Allocate(kernel.layout));
  ++allocated_;
  gpu::DescriptorWriter writer(set);
  uint32_t binding = 0;
  for (const gpu::Buffer* b : buffers) {
    writer.BindBuffer(binding++, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, b->handle());
  }
  writer.Update(*ctx_);
  Op op{&kernel, set, {}, push_bytes, groups};
  std::memcpy(op.push.data(), push, push_bytes);
  ops_.push_back(op);
  return absl::OkStatus();
}

absl::StatusOr<const gpu::Buffer*> Recorder::Scratch(uint64_t bytes) {
  ASSIGN_OR_RETURN(gpu::Buffer b, StorageBuffer(*ctx_, bytes));
  scratch_.push_back(std::move(b));
  return &scratch_.back();
}

absl::Status Recorder::Submit(absl::string_view what) {
  std::vector<Op> ops = std::move(ops_);
  ops_.clear();
  return ctx_->Submit(what, [&](VkCommandBuffer cmd) {
    for (const Op& op : ops) {
      vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, op.kernel->pipeline.handle());
      vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, op.kernel->pipeline.layout(), 0,
                              1, &op.set, 0, nullptr);
      vkCmdPushConstants(cmd, op.kernel->pipeline.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0,
                         op.push_bytes, op.push.data());
      vkCmdDispatch(cmd, op.groups, 1, 1);
      gpu::ComputeToComputeBarrier(cmd);
    }
  });
}

absl::Status RecordScan(Recorder& rec, const OctreeKernels& k, const gpu::Buffer& data,
                        uint32_t n) {
  if (n == 0) return absl::OkStatus();
  const uint32_t blocks = DivUp(n, kBlock);
  ASSIGN_OR_RETURN(const gpu::Buffer* sums, rec.Scratch(uint64_t{blocks} * 4));
  RETURN_IF_ERROR(rec.Dispatch(k.scan_local, {&data, sums}, &n, 4, blocks));
  if (blocks == 1) return absl::OkStatus();  // one block: its scan is already global
  RETURN_IF_ERROR(RecordScan(rec, k, *sums, blocks));
  return rec.Dispatch(k.scan_add, {&data, sums}, &n, 4, blocks);
}

absl::Status RecordRadixSort(Recorder& rec, const OctreeKernels& k, const gpu::Buffer& keys,
                             const gpu::Buffer& vals, uint32_t n, uint32_t key_bits) {
  if (n == 0) return absl::OkStatus();
  const uint32_t blocks = DivUp(n, kBlock);
  const uint32_t digits = 1u << kRadixBits;
  uint32_t passes = DivUp(key_bits, kRadixBits);
  passes += passes % 2;  // even: the sorted data ends in `keys`/`vals`
  ASSIGN_OR_RETURN(const gpu::Buffer* keys_tmp, rec.Scratch(uint64_t{n} * 4));
  ASSIGN_OR_RETURN(const gpu::Buffer* vals_tmp, rec.Scratch(uint64_t{n} * 4));
  ASSIGN_OR_RETURN(const gpu::Buffer* counts, rec.Scratch(uint64_t{blocks} * digits * 4));
  const gpu::Buffer* src[2] = {&keys, &vals};
  const gpu::Buffer* dst[2] = {keys_tmp, vals_tmp};
  for (uint32_t pass = 0; pass < passes; ++pass) {
    const uint32_t push[3] = {n, pass * kRadixBits, blocks};
    RETURN_IF_ERROR(rec.Dispatch(k.radix_count, {src[0], counts}, push, 12, blocks));
    RETURN_IF_ERROR(RecordScan(rec, k, *counts, blocks * digits));
    RETURN_IF_ERROR(
        rec.Dispatch(k.radix_scatter, {src[0], src[1], counts, dst[0], dst[1]}, push, 12, blocks));
    std::swap(src[0], dst[0]);
    std::swap(src[1], dst[1]);
  }
  return absl::OkStatus();
}

}  // namespace cloudgi::octree
