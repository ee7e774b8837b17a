#include "server/bake/direct_light_pass.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "cloudgi_shaders.h"
#include "common/status_macros.h"
#include "server/gpu/commands.h"

namespace cloudgi {
namespace {

struct DirectPush {
  int32_t width, height;
  uint32_t first_light, light_count, accumulate;
};

struct DownsamplePush {
  int32_t width, height, factor;
};

VkDescriptorSetLayoutBinding Binding(uint32_t binding, VkDescriptorType type) {
  return {binding, type, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr};
}

}  // namespace

absl::StatusOr<DirectLightPass> DirectLightPass::Create(const gpu::Context& ctx) {
  DirectLightPass p;
  ASSIGN_OR_RETURN(p.layout_, gpu::DescriptorSetLayout::Create(
                                  ctx, {Binding(0, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE),
                                        Binding(1, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE),
                                        Binding(2, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE),
                                        Binding(3, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER)}));
  ASSIGN_OR_RETURN(
      p.shader_, gpu::ShaderModule::Create(ctx, spv::kSpv_direct_comp, spv::kSpv_direct_comp_words,
                                           "direct.comp"));
  ASSIGN_OR_RETURN(p.pipeline_, gpu::ComputePipeline::Create(ctx, p.shader_, {p.layout_.handle()},
                                                             sizeof(DirectPush)));
  return p;
}

absl::Status DirectLightPass::Run(const gpu::Context& ctx, absl::string_view what,
                                  const GBuffer& gbuffer, const std::vector<GpuLight>& lights,
                                  const gpu::Image& radiance) const {
  const VkDeviceSize bytes = std::max<size_t>(1, lights.size()) * sizeof(GpuLight);
  ASSIGN_OR_RETURN(gpu::Buffer light_buffer,
                   gpu::Buffer::Create(ctx, bytes, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT));
  light_buffer.Upload(lights.data(), lights.size() * sizeof(GpuLight));
  ASSIGN_OR_RETURN(
      gpu::DescriptorPool pool,
      gpu::DescriptorPool::Create(
          ctx, 1, {{VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, 3}, {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1}}));
  ASSIGN_OR_RETURN(VkDescriptorSet set, pool.Allocate(layout_));
  gpu::DescriptorWriter(set)
      .BindImage(0, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, gbuffer.position.view(), VK_NULL_HANDLE,
                 VK_IMAGE_LAYOUT_GENERAL)
      .BindImage(1, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, gbuffer.normal.view(), VK_NULL_HANDLE,
                 VK_IMAGE_LAYOUT_GENERAL)
      .BindImage(2, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, radiance.view(), VK_NULL_HANDLE,
                 VK_IMAGE_LAYOUT_GENERAL)
      .BindBuffer(3, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, light_buffer.handle())
      .Update(ctx);
  const uint32_t w = radiance.width(), h = radiance.height();
  return ctx.Submit(absl::StrCat("direct light of ", what), [&](VkCommandBuffer cmd) {
    gpu::DiscardToGeneral(cmd, radiance);
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_.handle());
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_.layout(), 0, 1, &set, 0,
                            nullptr);
    // Batches in a fixed order; the first (possibly empty) one overwrites, so the sum is the
    // same on every run.
    uint32_t first = 0;
    do {
      const uint32_t count =
          std::min<uint32_t>(kLightsPerBatch, static_cast<uint32_t>(lights.size()) - first);
      const DirectPush push{static_cast<int32_t>(w), static_cast<int32_t>(h), first, count,
                            first > 0 ? 1u : 0u};
      if (first > 0) gpu::ComputeToComputeBarrier(cmd);
      vkCmdPushConstants(cmd, pipeline_.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(push),
                         &push);
      vkCmdDispatch(cmd, Groups(w), Groups(h), 1);
      first += count;
    } while (first < lights.size());
  });
}

absl::StatusOr<DownsamplePass> DownsamplePass::Create(const gpu::Context& ctx) {
  DownsamplePass p;
  ASSIGN_OR_RETURN(p.layout_, gpu::DescriptorSetLayout::Create(
                                  ctx, {Binding(0, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE),
                                        Binding(1, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE)}));
  ASSIGN_OR_RETURN(p.shader_,
                   gpu::ShaderModule::Create(ctx, spv::kSpv_downsample_comp,
                                             spv::kSpv_downsample_comp_words, "downsample.comp"));
  ASSIGN_OR_RETURN(p.pipeline_, gpu::ComputePipeline::Create(ctx, p.shader_, {p.layout_.handle()},
                                                             sizeof(DownsamplePush)));
  return p;
}

absl::Status DownsamplePass::Run(const gpu::Context& ctx, absl::string_view what,
                                 const gpu::Image& samples, int factor,
                                 const gpu::Image& texels) const {
  ASSIGN_OR_RETURN(gpu::DescriptorPool pool,
                   gpu::DescriptorPool::Create(ctx, 1, {{VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, 2}}));
  ASSIGN_OR_RETURN(VkDescriptorSet set, pool.Allocate(layout_));
  gpu::DescriptorWriter(set)
      .BindImage(0, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, samples.view(), VK_NULL_HANDLE,
                 VK_IMAGE_LAYOUT_GENERAL)
      .BindImage(1, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, texels.view(), VK_NULL_HANDLE,
                 VK_IMAGE_LAYOUT_GENERAL)
      .Update(ctx);
  const uint32_t w = texels.width(), h = texels.height();
  return ctx.Submit(absl::StrCat("downsample of ", what), [&](VkCommandBuffer cmd) {
    gpu::DiscardToGeneral(cmd, texels);
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_.handle());
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_.layout(), 0, 1, &set, 0,
                            nullptr);
    const DownsamplePush push{static_cast<int32_t>(w), static_cast<int32_t>(h), factor};
    vkCmdPushConstants(cmd, pipeline_.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(push),
                       &push);
    vkCmdDispatch(cmd, Groups(w), Groups(h), 1);
  });
}

}  // namespace cloudgi
