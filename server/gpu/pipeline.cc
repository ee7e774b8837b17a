#include "server/gpu/pipeline.h"

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "server/gpu/vk_status.h"

namespace cloudgi::gpu {
namespace {

absl::StatusOr<DeviceHandle<VkPipelineLayout, vkDestroyPipelineLayout>> CreateLayout(
    const Context& ctx, const std::vector<VkDescriptorSetLayout>& sets, uint32_t push_bytes,
    VkShaderStageFlags push_stages) {
  VkPushConstantRange push{push_stages, 0, push_bytes};
  VkPipelineLayoutCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO;
  info.setLayoutCount = static_cast<uint32_t>(sets.size());
  info.pSetLayouts = sets.data();
  info.pushConstantRangeCount = push_bytes > 0 ? 1 : 0;
  info.pPushConstantRanges = &push;
  VkPipelineLayout layout = VK_NULL_HANDLE;
  RETURN_IF_VK_ERROR(vkCreatePipelineLayout(ctx.device(), &info, nullptr, &layout),
                     "vkCreatePipelineLayout");
  return DeviceHandle<VkPipelineLayout, vkDestroyPipelineLayout>(ctx.device(), layout);
}

VkPipelineShaderStageCreateInfo Stage(VkShaderStageFlagBits stage, const ShaderModule& module) {
  VkPipelineShaderStageCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
  info.stage = stage;
  info.module = module.handle();
  info.pName = "main";
  return info;
}

}  // namespace

absl::StatusOr<ShaderModule> ShaderModule::Create(const Context& ctx, const uint32_t* words,
                                                  size_t word_count, absl::string_view name) {
  VkShaderModuleCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO;
  info.codeSize = word_count * sizeof(uint32_t);
  info.pCode = words;
  VkShaderModule module = VK_NULL_HANDLE;
  RETURN_IF_VK_ERROR(vkCreateShaderModule(ctx.device(), &info, nullptr, &module),
                     absl::StrCat("vkCreateShaderModule(", name, ")"));
  ShaderModule m;
  m.module_ = {ctx.device(), module};
  return m;
}

absl::StatusOr<DescriptorSetLayout> DescriptorSetLayout::Create(
    const Context& ctx, const std::vector<VkDescriptorSetLayoutBinding>& bindings) {
  VkDescriptorSetLayoutCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO;
  info.bindingCount = static_cast<uint32_t>(bindings.size());
  info.pBindings = bindings.data();
  VkDescriptorSetLayout layout = VK_NULL_HANDLE;
  RETURN_IF_VK_ERROR(vkCreateDescriptorSetLayout(ctx.device(), &info, nullptr, &layout),
                     "vkCreateDescriptorSetLayout");
  DescriptorSetLayout l;
  l.layout_ = {ctx.device(), layout};
  return l;
}

absl::StatusOr<DescriptorPool> DescriptorPool::Create(
    const Context& ctx, uint32_t max_sets, const std::vector<VkDescriptorPoolSize>& sizes) {
  VkDescriptorPoolCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO;
  info.maxSets = max_sets;
  info.poolSizeCount = static_cast<uint32_t>(sizes.size());
  info.pPoolSizes = sizes.data();
  VkDescriptorPool pool = VK_NULL_HANDLE;
  RETURN_IF_VK_ERROR(vkCreateDescriptorPool(ctx.device(), &info, nullptr, &pool),
                     "vkCreateDescriptorPool");
  DescriptorPool p;
  p.device_ = ctx.device();
  p.pool_ = {ctx.device(), pool};
  return p;
}

absl::StatusOr<VkDescriptorSet> DescriptorPool::Allocate(const DescriptorSetLayout& layout) const {
  VkDescriptorSetLayout l = layout.handle();
  VkDescriptorSetAllocateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO;
  info.descriptorPool = pool_.get();
  info.descriptorSetCount = 1;
  info.pSetLayouts = &l;
  VkDescriptorSet set = VK_NULL_HANDLE;
  RETURN_IF_VK_ERROR(vkAllocateDescriptorSets(device_, &info, &set), "vkAllocateDescriptorSets");
  return set;
}

DescriptorWriter& DescriptorWriter::BindBuffer(uint32_t binding, VkDescriptorType type,
                                               VkBuffer buffer, VkDeviceSize offset,
                                               VkDeviceSize range) {
  buffers_.push_back({buffer, offset, range});
  AddWrite(binding, type).pBufferInfo = &buffers_.back();
  return *this;
}

DescriptorWriter& DescriptorWriter::BindImage(uint32_t binding, VkDescriptorType type,
                                              VkImageView view, VkSampler sampler,
                                              VkImageLayout layout) {
  images_.push_back({sampler, view, layout});
  AddWrite(binding, type).pImageInfo = &images_.back();
  return *this;
}

VkWriteDescriptorSet& DescriptorWriter::AddWrite(uint32_t binding, VkDescriptorType type) {
  VkWriteDescriptorSet& w = writes_.emplace_back();
  w.sType = VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET;
  w.dstSet = set_;
  w.dstBinding = binding;
  w.descriptorCount = 1;
  w.descriptorType = type;
  return w;
}

void DescriptorWriter::Update(const Context& ctx) {
  vkUpdateDescriptorSets(ctx.device(), static_cast<uint32_t>(writes_.size()), writes_.data(), 0,
                         nullptr);
}

absl::StatusOr<ComputePipeline> ComputePipeline::Create(
    const Context& ctx, const ShaderModule& shader, const std::vector<VkDescriptorSetLayout>& sets,
    uint32_t push_constant_bytes) {
  ComputePipeline p;
  ASSIGN_OR_RETURN(p.layout_,
                   CreateLayout(ctx, sets, push_constant_bytes, VK_SHADER_STAGE_COMPUTE_BIT));
  VkComputePipelineCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO;
  info.stage = Stage(VK_SHADER_STAGE_COMPUTE_BIT, shader);
  info.layout = p.layout_.get();
  VkPipeline pipeline = VK_NULL_HANDLE;
  RETURN_IF_VK_ERROR(
      vkCreateComputePipelines(ctx.device(), VK_NULL_HANDLE, 1, &info, nullptr, &pipeline),
      "vkCreateComputePipelines");
  p.pipeline_ = {ctx.device(), pipeline};
  return p;
}

namespace {

// The fixed-function state of every graphics pipeline here, filled in place (the create-infos
// point at each other, so the struct must not move once built).
struct FixedState {
  explicit FixedState(const GraphicsPipelineDesc& desc) {
    vertex.sType = VK_STRUCTURE_TYPE_PIPELINE_VERTEX_INPUT_STATE_CREATE_INFO;
    vertex.vertexBindingDescriptionCount = static_cast<uint32_t>(desc.vertex_bindings.size());
    vertex.pVertexBindingDescriptions = desc.vertex_bindings.data();
    vertex.vertexAttributeDescriptionCount = static_cast<uint32_t>(desc.vertex_attributes.size());
    vertex.pVertexAttributeDescriptions = desc.vertex_attributes.data();
    assembly.sType = VK_STRUCTURE_TYPE_PIPELINE_INPUT_ASSEMBLY_STATE_CREATE_INFO;
    assembly.topology = VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST;
    viewport.sType = VK_STRUCTURE_TYPE_PIPELINE_VIEWPORT_STATE_CREATE_INFO;
    viewport.viewportCount = 1;
    viewport.scissorCount = 1;
    raster.sType = VK_STRUCTURE_TYPE_PIPELINE_RASTERIZATION_STATE_CREATE_INFO;
    raster.polygonMode = VK_POLYGON_MODE_FILL;
    raster.cullMode = VK_CULL_MODE_NONE;
    raster.frontFace = VK_FRONT_FACE_COUNTER_CLOCKWISE;
    raster.lineWidth = 1.0f;
    multisample.sType = VK_STRUCTURE_TYPE_PIPELINE_MULTISAMPLE_STATE_CREATE_INFO;
    multisample.rasterizationSamples = VK_SAMPLE_COUNT_1_BIT;
    blend.resize(desc.color_formats.size());
    for (auto& b : blend) b.colorWriteMask = 0xF;  // RGBA, no blending
    blending.sType = VK_STRUCTURE_TYPE_PIPELINE_COLOR_BLEND_STATE_CREATE_INFO;
    blending.attachmentCount = static_cast<uint32_t>(blend.size());
    blending.pAttachments = blend.data();
    dynamic.sType = VK_STRUCTURE_TYPE_PIPELINE_DYNAMIC_STATE_CREATE_INFO;
    dynamic.dynamicStateCount = 2;
    dynamic.pDynamicStates = dynamic_states;
    rendering.sType = VK_STRUCTURE_TYPE_PIPELINE_RENDERING_CREATE_INFO;
    rendering.colorAttachmentCount = static_cast<uint32_t>(desc.color_formats.size());
    rendering.pColorAttachmentFormats = desc.color_formats.data();
    rendering.depthAttachmentFormat = desc.depth_format;
    depth.sType = VK_STRUCTURE_TYPE_PIPELINE_DEPTH_STENCIL_STATE_CREATE_INFO;
    depth.depthTestEnable = desc.depth_format != VK_FORMAT_UNDEFINED ? VK_TRUE : VK_FALSE;
    depth.depthWriteEnable = depth.depthTestEnable;
    depth.depthCompareOp = VK_COMPARE_OP_LESS;
  }
  FixedState(const FixedState&) = delete;
  FixedState& operator=(const FixedState&) = delete;

  VkPipelineVertexInputStateCreateInfo vertex{};
  VkPipelineInputAssemblyStateCreateInfo assembly{};
  VkPipelineViewportStateCreateInfo viewport{};
  VkPipelineRasterizationStateCreateInfo raster{};
  VkPipelineMultisampleStateCreateInfo multisample{};
  std::vector<VkPipelineColorBlendAttachmentState> blend;
  VkPipelineColorBlendStateCreateInfo blending{};
  VkDynamicState dynamic_states[2] = {VK_DYNAMIC_STATE_VIEWPORT, VK_DYNAMIC_STATE_SCISSOR};
  VkPipelineDynamicStateCreateInfo dynamic{};
  VkPipelineRenderingCreateInfo rendering{};
  VkPipelineDepthStencilStateCreateInfo depth{};
};

}  // namespace

absl::StatusOr<GraphicsPipeline> GraphicsPipeline::Create(const Context& ctx,
                                                          const GraphicsPipelineDesc& desc) {
  GraphicsPipeline p;
  ASSIGN_OR_RETURN(p.layout_,
                   CreateLayout(ctx, desc.sets, desc.push_constant_bytes,
                                VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT));
  const VkPipelineShaderStageCreateInfo stages[] = {
      Stage(VK_SHADER_STAGE_VERTEX_BIT, *desc.vertex),
      Stage(VK_SHADER_STAGE_FRAGMENT_BIT, *desc.fragment)};
  const FixedState fixed(desc);
  VkGraphicsPipelineCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO;
  info.pNext = &fixed.rendering;  // dynamic rendering: formats instead of a render pass
  info.stageCount = 2;
  info.pStages = stages;
  info.pVertexInputState = &fixed.vertex;
  info.pInputAssemblyState = &fixed.assembly;
  info.pViewportState = &fixed.viewport;
  info.pRasterizationState = &fixed.raster;
  info.pMultisampleState = &fixed.multisample;
  info.pColorBlendState = &fixed.blending;
  info.pDepthStencilState = &fixed.depth;
  info.pDynamicState = &fixed.dynamic;
  info.layout = p.layout_.get();
  VkPipeline pipeline = VK_NULL_HANDLE;
  RETURN_IF_VK_ERROR(
      vkCreateGraphicsPipelines(ctx.device(), VK_NULL_HANDLE, 1, &info, nullptr, &pipeline),
      "vkCreateGraphicsPipelines");
  p.pipeline_ = {ctx.device(), pipeline};
  return p;
}

}  // namespace cloudgi::gpu
