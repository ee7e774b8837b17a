#include "server/bake/gutter_pass.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "cloudgi_shaders.h"
#include "common/status_macros.h"
#include "server/bake/direct_light_pass.h"
#include "server/gpu/commands.h"

namespace cloudgi {
namespace {

struct SizePush {
  int32_t width, height;
};
struct JfaPush {
  int32_t width, height, step;
};

VkDescriptorSetLayoutBinding StorageImage(uint32_t binding) {
  return {binding, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr};
}

// Binds `images` as storage images 0..n-1 of a fresh set from `pool`.
absl::StatusOr<VkDescriptorSet> StorageSet(const gpu::Context& ctx, const gpu::DescriptorPool& pool,
                                           const gpu::DescriptorSetLayout& layout,
                                           std::initializer_list<const gpu::Image*> images) {
  ASSIGN_OR_RETURN(VkDescriptorSet set, pool.Allocate(layout));
  gpu::DescriptorWriter writer(set);
  uint32_t binding = 0;
  for (const gpu::Image* image : images) {
    writer.BindImage(binding++, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, image->view(), VK_NULL_HANDLE,
                     VK_IMAGE_LAYOUT_GENERAL);
  }
  writer.Update(ctx);
  return set;
}

absl::StatusOr<gpu::ComputePipeline> Pipeline(const gpu::Context& ctx, const gpu::ShaderModule& s,
                                              const gpu::DescriptorSetLayout& layout,
                                              uint32_t push_bytes) {
  return gpu::ComputePipeline::Create(ctx, s, {layout.handle()}, push_bytes);
}

}  // namespace

absl::StatusOr<GutterPass> GutterPass::Create(const gpu::Context& ctx) {
  GutterPass p;
  ASSIGN_OR_RETURN(p.seed_layout_,
                   gpu::DescriptorSetLayout::Create(ctx, {StorageImage(0), StorageImage(1)}));
  ASSIGN_OR_RETURN(p.jfa_layout_,
                   gpu::DescriptorSetLayout::Create(ctx, {StorageImage(0), StorageImage(1)}));
  ASSIGN_OR_RETURN(
      p.resolve_layout_,
      gpu::DescriptorSetLayout::Create(ctx, {StorageImage(0), StorageImage(1), StorageImage(2)}));
  ASSIGN_OR_RETURN(p.seed_shader_,
                   gpu::ShaderModule::Create(ctx, spv::kSpv_gutter_seed_comp,
                                             spv::kSpv_gutter_seed_comp_words, "gutter_seed.comp"));
  ASSIGN_OR_RETURN(p.jfa_shader_,
                   gpu::ShaderModule::Create(ctx, spv::kSpv_gutter_jfa_comp,
                                             spv::kSpv_gutter_jfa_comp_words, "gutter_jfa.comp"));
  ASSIGN_OR_RETURN(p.resolve_shader_, gpu::ShaderModule::Create(ctx, spv::kSpv_gutter_resolve_comp,
                                                                spv::kSpv_gutter_resolve_comp_words,
                                                                "gutter_resolve.comp"));
  ASSIGN_OR_RETURN(p.seed_, Pipeline(ctx, p.seed_shader_, p.seed_layout_, sizeof(SizePush)));
  ASSIGN_OR_RETURN(p.jfa_, Pipeline(ctx, p.jfa_shader_, p.jfa_layout_, sizeof(JfaPush)));
  ASSIGN_OR_RETURN(p.resolve_,
                   Pipeline(ctx, p.resolve_shader_, p.resolve_layout_, sizeof(SizePush)));
  return p;
}

absl::Status GutterPass::Run(const gpu::Context& ctx, absl::string_view what,
                             const gpu::Image& radiance, const gpu::Image& result) const {
  const uint32_t w = radiance.width(), h = radiance.height();
  ASSIGN_OR_RETURN(gpu::Image seeds_a,
                   gpu::Image::Create(ctx, w, h, VK_FORMAT_R32_UINT, VK_IMAGE_USAGE_STORAGE_BIT));
  ASSIGN_OR_RETURN(gpu::Image seeds_b,
                   gpu::Image::Create(ctx, w, h, VK_FORMAT_R32_UINT, VK_IMAGE_USAGE_STORAGE_BIT));
  ASSIGN_OR_RETURN(gpu::DescriptorPool pool,
                   gpu::DescriptorPool::Create(ctx, 5, {{VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, 11}}));
  ASSIGN_OR_RETURN(VkDescriptorSet seed_set,
                   StorageSet(ctx, pool, seed_layout_, {&radiance, &seeds_a}));
  ASSIGN_OR_RETURN(VkDescriptorSet a_to_b,
                   StorageSet(ctx, pool, jfa_layout_, {&seeds_a, &seeds_b}));
  ASSIGN_OR_RETURN(VkDescriptorSet b_to_a,
                   StorageSet(ctx, pool, jfa_layout_, {&seeds_b, &seeds_a}));
  ASSIGN_OR_RETURN(VkDescriptorSet resolve_a,
                   StorageSet(ctx, pool, resolve_layout_, {&radiance, &seeds_a, &result}));
  ASSIGN_OR_RETURN(VkDescriptorSet resolve_b,
                   StorageSet(ctx, pool, resolve_layout_, {&radiance, &seeds_b, &result}));

  // Steps n/2, n/4, ..., 1 (n = the next power of two of the larger side), then one more step
  // of 1 ("JFA+1") to mend the rare misses of plain jump flooding.
  std::vector<int32_t> steps;
  uint32_t n = 1;
  while (n < std::max(w, h)) n *= 2;
  for (uint32_t s = std::max(1u, n / 2); s >= 1; s /= 2) steps.push_back(static_cast<int32_t>(s));
  steps.push_back(1);

  const SizePush size{static_cast<int32_t>(w), static_cast<int32_t>(h)};
  return ctx.Submit(absl::StrCat("gutter of ", what), [&](VkCommandBuffer cmd) {
    gpu::DiscardToGeneral(cmd, seeds_a);
    gpu::DiscardToGeneral(cmd, seeds_b);
    gpu::DiscardToGeneral(cmd, result);
    auto dispatch = [&](const gpu::ComputePipeline& p, VkDescriptorSet set, const void* push,
                        uint32_t push_bytes) {
      vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, p.handle());
      vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, p.layout(), 0, 1, &set, 0,
                              nullptr);
      vkCmdPushConstants(cmd, p.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, push_bytes, push);
      vkCmdDispatch(cmd, Groups(w), Groups(h), 1);
      gpu::ComputeToComputeBarrier(cmd);
    };
    dispatch(seed_, seed_set, &size, sizeof(size));
    bool in_a = true;  // which seed image holds the latest result
    for (const int32_t step : steps) {
      const JfaPush push{size.width, size.height, step};
      dispatch(jfa_, in_a ? a_to_b : b_to_a, &push, sizeof(push));
      in_a = !in_a;
    }
    dispatch(resolve_, in_a ? resolve_a : resolve_b, &size, sizeof(size));
  });
}

}  // namespace cloudgi
