// Shader modules, descriptor layouts/pools/sets and pipelines. Move-only RAII handles; a pass
// creates these once and then only records commands.
#ifndef CLOUDGI_SERVER_GPU_PIPELINE_H_
#define CLOUDGI_SERVER_GPU_PIPELINE_H_

#include <vulkan/vulkan.h>

#include <cstddef>
#include <cstdint>
#include <deque>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "server/gpu/context.h"

namespace cloudgi::gpu {

// Move-only owner of one device-level handle destroyed with `Destroy(device, handle, nullptr)`.
template <typename T, void (*Destroy)(VkDevice, T, const VkAllocationCallbacks*)>
class DeviceHandle {
 public:
  DeviceHandle() = default;
  DeviceHandle(VkDevice device, T handle) : device_(device), handle_(handle) {}
  DeviceHandle(DeviceHandle&& o) noexcept { *this = std::move(o); }
  DeviceHandle& operator=(DeviceHandle&& o) noexcept {
    if (this != &o) {
      Reset();
      device_ = o.device_;
      handle_ = o.handle_;
      o.handle_ = VK_NULL_HANDLE;
    }
    return *this;
  }
  DeviceHandle(const DeviceHandle&) = delete;
  DeviceHandle& operator=(const DeviceHandle&) = delete;
  ~DeviceHandle() { Reset(); }
  T get() const { return handle_; }

 private:
  void Reset() {
    if (handle_ != VK_NULL_HANDLE) Destroy(device_, handle_, nullptr);
    handle_ = VK_NULL_HANDLE;
  }
  VkDevice device_ = VK_NULL_HANDLE;
  T handle_ = VK_NULL_HANDLE;
};

class ShaderModule {
 public:
  // `words`: SPIR-V as embedded by cmake/Shaders.cmake; `name` is for errors.
  static absl::StatusOr<ShaderModule> Create(const Context& ctx, const uint32_t* words,
                                             size_t word_count, absl::string_view name);
  VkShaderModule handle() const { return module_.get(); }

 private:
  DeviceHandle<VkShaderModule, vkDestroyShaderModule> module_;
};

class DescriptorSetLayout {
 public:
  static absl::StatusOr<DescriptorSetLayout> Create(
      const Context& ctx, const std::vector<VkDescriptorSetLayoutBinding>& bindings);
  VkDescriptorSetLayout handle() const { return layout_.get(); }

 private:
  DeviceHandle<VkDescriptorSetLayout, vkDestroyDescriptorSetLayout> layout_;
};

// A pool whose sets live until the pool dies (no per-set free).
class DescriptorPool {
 public:
  static absl::StatusOr<DescriptorPool> Create(const Context& ctx, uint32_t max_sets,
                                               const std::vector<VkDescriptorPoolSize>& sizes);
  absl::StatusOr<VkDescriptorSet> Allocate(const DescriptorSetLayout& layout) const;

 private:
  VkDevice device_ = VK_NULL_HANDLE;
  DeviceHandle<VkDescriptorPool, vkDestroyDescriptorPool> pool_;
};

// Collects descriptor writes for one set and applies them with one vkUpdateDescriptorSets.
class DescriptorWriter {
 public:
  explicit DescriptorWriter(VkDescriptorSet set) : set_(set) {}
  DescriptorWriter& BindBuffer(uint32_t binding, VkDescriptorType type, VkBuffer buffer,
                               VkDeviceSize offset = 0, VkDeviceSize range = VK_WHOLE_SIZE);
  // For storage images pass sampler = VK_NULL_HANDLE and layout GENERAL.
  DescriptorWriter& BindImage(uint32_t binding, VkDescriptorType type, VkImageView view,
                              VkSampler sampler, VkImageLayout layout);
  void Update(const Context& ctx);

 private:
  VkDescriptorSet set_;
  // One descriptor of `type` at `binding`; the caller points it at its buffer or image info.
  VkWriteDescriptorSet& AddWrite(uint32_t binding, VkDescriptorType type);

  std::deque<VkDescriptorBufferInfo> buffers_;  // deque: stable addresses for the writes
  std::deque<VkDescriptorImageInfo> images_;
  std::vector<VkWriteDescriptorSet> writes_;
};

class ComputePipeline {
 public:
  static absl::StatusOr<ComputePipeline> Create(const Context& ctx, const ShaderModule& shader,
                                                const std::vector<VkDescriptorSetLayout>& sets,
                                                uint32_t push_constant_bytes);
  VkPipeline handle() const { return pipeline_.get(); }
  VkPipelineLayout layout() const { return layout_.get(); }

 private:
  DeviceHandle<VkPipelineLayout, vkDestroyPipelineLayout> layout_;
  DeviceHandle<VkPipeline, vkDestroyPipeline> pipeline_;
};

struct GraphicsPipelineDesc {
  const ShaderModule* vertex = nullptr;
  const ShaderModule* fragment = nullptr;
  std::vector<VkVertexInputBindingDescription> vertex_bindings;
  std::vector<VkVertexInputAttributeDescription> vertex_attributes;
  std::vector<VkFormat> color_formats;  // dynamic rendering colour attachments
  // VK_FORMAT_UNDEFINED: no depth attachment; else depth test LESS with depth writes.
  VkFormat depth_format = VK_FORMAT_UNDEFINED;
  std::vector<VkDescriptorSetLayout> sets;
  uint32_t push_constant_bytes = 0;  // visible to vertex + fragment stages
};

// Triangle lists, no culling, no blending, optional depth test (desc.depth_format); viewport and
// scissor are dynamic state.
class GraphicsPipeline {
 public:
  static absl::StatusOr<GraphicsPipeline> Create(const Context& ctx,
                                                 const GraphicsPipelineDesc& desc);
  VkPipeline handle() const { return pipeline_.get(); }
  VkPipelineLayout layout() const { return layout_.get(); }

 private:
  DeviceHandle<VkPipelineLayout, vkDestroyPipelineLayout> layout_;
  DeviceHandle<VkPipeline, vkDestroyPipeline> pipeline_;
};

}  // namespace cloudgi::gpu

#endif  // CLOUDGI_SERVER_GPU_PIPELINE_H_
