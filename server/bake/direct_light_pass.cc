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

// Mirror of Push in shaders/direct_shadowed.comp (and direct_masked.comp).
struct ShadowedPush {
  int32_t width, height;
  glm::ivec2 origin;  // the G-buffer chunk's first sample in the model's raster
  uint32_t light, view, accumulate;
  int32_t supersample;
};
static_assert(sizeof(ShadowedPush) == 32);

struct DownsamplePush {
  int32_t width, height;  // of the chunk, in texels
  glm::ivec2 origin;      // texels
  int32_t factor;
};
static_assert(sizeof(DownsamplePush) == 20);

VkDescriptorSetLayoutBinding Binding(uint32_t binding, VkDescriptorType type) {
  return {binding, type, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr};
}

}  // namespace

absl::StatusOr<DirectLightPass> DirectLightPass::Create(const gpu::Context& ctx) {
  DirectLightPass p;
  constexpr VkDescriptorType kImage = VK_DESCRIPTOR_TYPE_STORAGE_IMAGE;
  constexpr VkDescriptorType kBuffer = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
  ASSIGN_OR_RETURN(
      p.layout_, gpu::DescriptorSetLayout::Create(ctx, {Binding(0, kImage), Binding(1, kImage),
                                                        Binding(2, kImage), Binding(3, kBuffer)}));
  ASSIGN_OR_RETURN(
      p.shader_, gpu::ShaderModule::Create(ctx, spv::kSpv_direct_comp, spv::kSpv_direct_comp_words,
                                           "direct.comp"));
  ASSIGN_OR_RETURN(p.pipeline_, gpu::ComputePipeline::Create(ctx, p.shader_, {p.layout_.handle()},
                                                             sizeof(DirectPush)));
  ASSIGN_OR_RETURN(p.shadowed_layout_,
                   gpu::DescriptorSetLayout::Create(
                       ctx, {Binding(0, kImage), Binding(1, kImage), Binding(2, kImage),
                             Binding(3, kBuffer), Binding(4, kImage), Binding(5, kBuffer)}));
  ASSIGN_OR_RETURN(
      p.shadowed_shader_,
      gpu::ShaderModule::Create(ctx, spv::kSpv_direct_shadowed_comp,
                                spv::kSpv_direct_shadowed_comp_words, "direct_shadowed.comp"));
  ASSIGN_OR_RETURN(p.shadowed_pipeline_, gpu::ComputePipeline::Create(ctx, p.shadowed_shader_,
                                                                      {p.shadowed_layout_.handle()},
                                                                      sizeof(ShadowedPush)));
  ASSIGN_OR_RETURN(p.masked_layout_,
                   gpu::DescriptorSetLayout::Create(
                       ctx, {Binding(0, kImage), Binding(1, kImage), Binding(2, kImage),
                             Binding(3, kBuffer), Binding(4, kImage)}));
  ASSIGN_OR_RETURN(p.masked_shader_, gpu::ShaderModule::Create(ctx, spv::kSpv_direct_masked_comp,
                                                               spv::kSpv_direct_masked_comp_words,
                                                               "direct_masked.comp"));
  ASSIGN_OR_RETURN(p.masked_pipeline_,
                   gpu::ComputePipeline::Create(ctx, p.masked_shader_, {p.masked_layout_.handle()},
                                                sizeof(ShadowedPush)));
  return p;
}

uint32_t DirectLightPass::Order(const std::vector<GpuLight>& lights,
                                const std::vector<std::string>& light_ids, ShadowMapCache* shadows,
                                const std::map<std::string, const gpu::Image*>& masks,
                                std::vector<GpuLight>* ordered, std::vector<Shadowed>* shadowed) {
  std::vector<size_t> sources;  // lights[] index of each shadowed light
  for (size_t i = 0; i < lights.size(); ++i) {
    bool has_map = false;
    if (shadows != nullptr && i < light_ids.size() && shadows->Has(light_ids[i])) {
      shadowed->push_back({0, i});
      sources.push_back(i);
      has_map = true;
    }
    if (!has_map && i < light_ids.size()) {
      const auto it = masks.find(light_ids[i]);
      if (it != masks.end()) {
        shadowed->push_back({0, i, it->second});
        sources.push_back(i);
        has_map = true;
      }
    }
    if (!has_map) ordered->push_back(lights[i]);
  }
  const uint32_t unshadowed = static_cast<uint32_t>(ordered->size());
  for (size_t k = 0; k < shadowed->size(); ++k) {
    (*shadowed)[k].light = static_cast<uint32_t>(ordered->size());
    ordered->push_back(lights[sources[k]]);
  }
  return unshadowed;
}

absl::Status DirectLightPass::Run(const gpu::Context& ctx, absl::string_view what,
                                  const GBuffer& gbuffer, const std::vector<GpuLight>& lights,
                                  const std::vector<std::string>& light_ids,
                                  ShadowMapCache* shadows,
                                  const std::map<std::string, const gpu::Image*>& masks,
                                  const gpu::Image& radiance) const {
  std::vector<GpuLight> ordered;
  std::vector<Shadowed> shadowed;
  const uint32_t unshadowed = Order(lights, light_ids, shadows, masks, &ordered, &shadowed);
  const VkDeviceSize bytes = std::max<size_t>(1, ordered.size()) * sizeof(GpuLight);
  ASSIGN_OR_RETURN(gpu::Buffer light_buffer,
                   gpu::Buffer::Create(ctx, bytes, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT));
  light_buffer.Upload(ordered.data(), ordered.size() * sizeof(GpuLight));
  const uint32_t n = static_cast<uint32_t>(shadowed.size());
  ASSIGN_OR_RETURN(gpu::DescriptorPool pool,
                   gpu::DescriptorPool::Create(ctx, 1 + n,
                                               {{VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, 3 + 4 * n},
                                                {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1 + 2 * n}}));
  const auto bind_common = [&](VkDescriptorSet set) {
    gpu::DescriptorWriter writer(set);
    writer
        .BindImage(0, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, gbuffer.position.view(), VK_NULL_HANDLE,
                   VK_IMAGE_LAYOUT_GENERAL)
        .BindImage(1, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, gbuffer.normal.view(), VK_NULL_HANDLE,
                   VK_IMAGE_LAYOUT_GENERAL)
        .BindImage(2, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, radiance.view(), VK_NULL_HANDLE,
                   VK_IMAGE_LAYOUT_GENERAL)
        .BindBuffer(3, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, light_buffer.handle());
    return writer;
  };
  ASSIGN_OR_RETURN(VkDescriptorSet set, pool.Allocate(layout_));
  bind_common(set).Update(ctx);
  const uint32_t w = radiance.width(), h = radiance.height();
  // The first submission overwrites `radiance` with the unshadowed batches; each adds the next
  // group of shadowed lights, as many as the cache holds pinned at once.
  size_t next = 0;
  bool first = true;
  do {
    std::vector<Shadowed> group;
    std::vector<VkDescriptorSet> sets;
    for (; next < shadowed.size(); ++next) {
      Shadowed s = shadowed[next];
      if (s.mask != nullptr) {
        ASSIGN_OR_RETURN(VkDescriptorSet ms, pool.Allocate(masked_layout_));
        bind_common(ms)
            .BindImage(4, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, s.mask->view(), VK_NULL_HANDLE,
                       VK_IMAGE_LAYOUT_GENERAL)
            .Update(ctx);
        sets.push_back(ms);
        group.push_back(s);
        continue;
      }
      ASSIGN_OR_RETURN(s.slot, shadows->Pin(light_ids[s.source]));
      if (s.slot < 0) break;  // the pool is full of this group's maps
      ASSIGN_OR_RETURN(VkDescriptorSet ss, pool.Allocate(shadowed_layout_));
      bind_common(ss)
          .BindImage(4, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, shadows->map(s.slot).view(),
                     VK_NULL_HANDLE, VK_IMAGE_LAYOUT_GENERAL)
          .BindBuffer(5, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, shadows->views().handle())
          .Update(ctx);
      sets.push_back(ss);
      group.push_back(s);
    }
    if (!first && group.empty()) {
      return absl::InternalError(
          absl::StrCat("direct light of ", what, ": a shadow map does not fit an empty pool"));
    }
    const absl::Status submitted =
        ctx.Submit(absl::StrCat("direct light of ", what), [&](VkCommandBuffer cmd) {
          if (first) {
            gpu::DiscardToGeneral(cmd, radiance);
            vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_.handle());
            vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_.layout(), 0, 1,
                                    &set, 0, nullptr);
            // Batches in a fixed order; the first (possibly empty) one overwrites, so the sum
            // is the same on every run.
            uint32_t batch = 0;
            do {
              const uint32_t count = std::min<uint32_t>(kLightsPerBatch, unshadowed - batch);
              const DirectPush push{static_cast<int32_t>(w), static_cast<int32_t>(h), batch, count,
                                    batch > 0 ? 1u : 0u};
              if (batch > 0) gpu::ComputeToComputeBarrier(cmd);
              vkCmdPushConstants(cmd, pipeline_.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0,
                                 sizeof(push), &push);
              vkCmdDispatch(cmd, Groups(w), Groups(h), 1);
              batch += count;
            } while (batch < unshadowed);
          }
          RecordShadowed(cmd, gbuffer, group, sets);
        });
    if (shadows != nullptr) shadows->Unpin();
    RETURN_IF_ERROR(submitted);
    first = false;
  } while (next < shadowed.size());
  return absl::OkStatus();
}

void DirectLightPass::RecordShadowed(VkCommandBuffer cmd, const GBuffer& gbuffer,
                                     const std::vector<Shadowed>& shadowed,
                                     const std::vector<VkDescriptorSet>& sets) const {
  const uint32_t w = gbuffer.position.width(), h = gbuffer.position.height();
  for (size_t k = 0; k < shadowed.size(); ++k) {
    const gpu::ComputePipeline& pipeline =
        shadowed[k].mask != nullptr ? masked_pipeline_ : shadowed_pipeline_;
    gpu::ComputeToComputeBarrier(cmd);  // after the previous dispatch's writes
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline.handle());
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline.layout(), 0, 1, &sets[k],
                            0, nullptr);
    const ShadowedPush push{static_cast<int32_t>(w),
                            static_cast<int32_t>(h),
                            gbuffer.origin,
                            shadowed[k].light,
                            static_cast<uint32_t>(std::max(shadowed[k].slot, 0)),
                            1u,
                            gbuffer.supersample};
    vkCmdPushConstants(cmd, pipeline.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(push), &push);
    vkCmdDispatch(cmd, Groups(w), Groups(h), 1);
  }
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
                                 const gpu::Image& samples, int factor, glm::ivec2 origin,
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
  const uint32_t w = samples.width() / static_cast<uint32_t>(factor);
  const uint32_t h = samples.height() / static_cast<uint32_t>(factor);
  return ctx.Submit(absl::StrCat("downsample of ", what), [&](VkCommandBuffer cmd) {
    if (origin == glm::ivec2(0)) {
      gpu::DiscardToGeneral(cmd, texels);
    } else {
      gpu::ComputeToComputeBarrier(cmd);
    }
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_.handle());
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_.layout(), 0, 1, &set, 0,
                            nullptr);
    const DownsamplePush push{static_cast<int32_t>(w), static_cast<int32_t>(h), origin, factor};
    vkCmdPushConstants(cmd, pipeline_.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(push),
                       &push);
    vkCmdDispatch(cmd, Groups(w), Groups(h), 1);
  });
}

}  // namespace cloudgi
