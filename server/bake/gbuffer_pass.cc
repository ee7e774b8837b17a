#include "server/bake/gbuffer_pass.h"

#include <glm/gtc/matrix_inverse.hpp>

#include "absl/strings/str_cat.h"
#include "cloudgi_shaders.h"
#include "common/status_macros.h"
#include "server/gpu/commands.h"

namespace cloudgi {
namespace {

struct GBufferVertex {
  glm::vec3 position;  // object space
  glm::vec3 normal;    // object space
  glm::vec2 uv0;
  glm::vec2 uv1;
};

// std140 mirror of CLOUDGI_GBUFFER_DRAW_BLOCK in shaders/common.glsl.
struct GBufferDraw {
  glm::mat4 world;
  glm::mat4 normal_matrix;
  glm::vec4 base_color;
  glm::vec4 emissive;
  glm::ivec4 textures;
};
static_assert(sizeof(GBufferDraw) == 176);

// One vertex per triangle corner, so a mesh without normals gets flat face normals.
std::vector<GBufferVertex> TriangleCorners(const MeshData& mesh) {
  std::vector<GBufferVertex> out;
  out.reserve(mesh.indices.size());
  for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    const uint32_t* idx = &mesh.indices[t];
    glm::vec3 face(0.0f);
    if (mesh.normals.empty()) {
      const glm::vec3 n = glm::cross(mesh.positions[idx[1]] - mesh.positions[idx[0]],
                                     mesh.positions[idx[2]] - mesh.positions[idx[0]]);
      const float len = glm::length(n);
      if (len > 0) face = n / len;
    }
    for (int k = 0; k < 3; ++k) {
      const uint32_t i = idx[k];
      out.push_back({mesh.positions[i], mesh.normals.empty() ? face : mesh.normals[i],
                     mesh.uv0.empty() ? glm::vec2(0.0f) : mesh.uv0[i], mesh.uv1[i]});
    }
  }
  return out;
}

GBufferDraw DrawData(const Model& model, const Material* m) {
  GBufferDraw d{};
  d.world = model.world;
  d.normal_matrix = glm::mat4(glm::inverseTranspose(glm::mat3(model.world)));
  d.base_color = m ? m->base_color_factor : glm::vec4(1.0f);
  d.emissive = m ? glm::vec4(m->emissive_factor * m->emissive_strength, 0.0f) : glm::vec4(0.0f);
  if (m) {
    d.textures = {m->base_color_texture.empty() ? 0 : 1, m->base_color_texcoord,
                  m->emissive_texture.empty() ? 0 : 1, m->emissive_texcoord};
  }
  return d;
}

VkRenderingAttachmentInfo ClearedAttachment(const gpu::Image& image) {
  VkRenderingAttachmentInfo a{};
  a.sType = VK_STRUCTURE_TYPE_RENDERING_ATTACHMENT_INFO;
  a.imageView = image.view();
  a.imageLayout = VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL;
  a.loadOp = VK_ATTACHMENT_LOAD_OP_CLEAR;
  a.storeOp = VK_ATTACHMENT_STORE_OP_STORE;
  a.clearValue.color = {{0.0f, 0.0f, 0.0f, 0.0f}};
  return a;
}

}  // namespace

absl::StatusOr<GBuffer> GBuffer::Create(const gpu::Context& ctx, uint32_t width, uint32_t height) {
  const VkImageUsageFlags usage = VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_STORAGE_BIT |
                                  VK_IMAGE_USAGE_TRANSFER_SRC_BIT;
  GBuffer g;
  ASSIGN_OR_RETURN(g.position, gpu::Image::Create(ctx, width, height, kFormat, usage));
  ASSIGN_OR_RETURN(g.normal, gpu::Image::Create(ctx, width, height, kFormat, usage));
  ASSIGN_OR_RETURN(g.albedo, gpu::Image::Create(ctx, width, height, kFormat, usage));
  ASSIGN_OR_RETURN(g.emission, gpu::Image::Create(ctx, width, height, kFormat, usage));
  return g;
}

absl::StatusOr<TextureCache> TextureCache::Create(const gpu::Context& ctx) {
  TextureCache c;
  ASSIGN_OR_RETURN(c.sampler_,
                   gpu::Sampler::Create(ctx, VK_FILTER_LINEAR, VK_SAMPLER_ADDRESS_MODE_REPEAT));
  const VkImageUsageFlags usage = VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT;
  ASSIGN_OR_RETURN(c.white_, gpu::Image::Create(ctx, 1, 1, VK_FORMAT_R8G8B8A8_SRGB, usage));
  const uint8_t white[4] = {255, 255, 255, 255};
  RETURN_IF_ERROR(gpu::UploadImage(ctx, c.white_, white, sizeof(white)));
  return c;
}

absl::StatusOr<const gpu::Image*> TextureCache::Get(const gpu::Context& ctx,
                                                    const std::string& hash,
                                                    const std::map<std::string, Image8>& textures) {
  if (hash.empty()) return &white_;
  if (auto it = images_.find(hash); it != images_.end()) return &it->second;
  const auto src = textures.find(hash);
  if (src == textures.end())
    return absl::InvalidArgumentError(absl::StrCat("texture ", hash, " missing"));
  const Image8& img = src->second;
  const VkImageUsageFlags usage = VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT;
  ASSIGN_OR_RETURN(gpu::Image image, gpu::Image::Create(ctx, static_cast<uint32_t>(img.width),
                                                        static_cast<uint32_t>(img.height),
                                                        VK_FORMAT_R8G8B8A8_SRGB, usage));
  RETURN_IF_ERROR(gpu::UploadImage(ctx, image, img.rgba.data(), img.rgba.size()));
  return &images_.emplace(hash, std::move(image)).first->second;
}

absl::StatusOr<GBufferPass> GBufferPass::Create(const gpu::Context& ctx) {
  GBufferPass p;
  const VkShaderStageFlags both = VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT;
  ASSIGN_OR_RETURN(p.layout_, gpu::DescriptorSetLayout::Create(
                                  ctx, {{0, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, 1, both, nullptr},
                                        {1, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 1,
                                         VK_SHADER_STAGE_FRAGMENT_BIT, nullptr},
                                        {2, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 1,
                                         VK_SHADER_STAGE_FRAGMENT_BIT, nullptr}}));
  ASSIGN_OR_RETURN(p.vertex_,
                   gpu::ShaderModule::Create(ctx, spv::kSpv_gbuffer_vert,
                                             spv::kSpv_gbuffer_vert_words, "gbuffer.vert"));
  ASSIGN_OR_RETURN(p.fragment_,
                   gpu::ShaderModule::Create(ctx, spv::kSpv_gbuffer_frag,
                                             spv::kSpv_gbuffer_frag_words, "gbuffer.frag"));
  gpu::GraphicsPipelineDesc desc;
  desc.vertex = &p.vertex_;
  desc.fragment = &p.fragment_;
  desc.vertex_bindings = {{0, sizeof(GBufferVertex), VK_VERTEX_INPUT_RATE_VERTEX}};
  desc.vertex_attributes = {{0, 0, VK_FORMAT_R32G32B32_SFLOAT, offsetof(GBufferVertex, position)},
                            {1, 0, VK_FORMAT_R32G32B32_SFLOAT, offsetof(GBufferVertex, normal)},
                            {2, 0, VK_FORMAT_R32G32_SFLOAT, offsetof(GBufferVertex, uv0)},
                            {3, 0, VK_FORMAT_R32G32_SFLOAT, offsetof(GBufferVertex, uv1)}};
  desc.color_formats.assign(4, GBuffer::kFormat);
  desc.sets = {p.layout_.handle()};
  ASSIGN_OR_RETURN(p.pipeline_, gpu::GraphicsPipeline::Create(ctx, desc));
  return p;
}

absl::StatusOr<GBufferPass::DrawResources> GBufferPass::Prepare(
    const gpu::Context& ctx, const Model& model, const MeshData& mesh,
    const std::vector<const Material*>& materials, const std::map<std::string, Image8>& textures,
    TextureCache& cache) const {
  DrawResources r;
  const std::vector<GBufferVertex> corners = TriangleCorners(mesh);
  const VkDeviceSize vertex_bytes =
      std::max<VkDeviceSize>(1, corners.size()) * sizeof(GBufferVertex);
  ASSIGN_OR_RETURN(r.vertices,
                   gpu::Buffer::Create(ctx, vertex_bytes, VK_BUFFER_USAGE_VERTEX_BUFFER_BIT));
  r.vertices.Upload(corners.data(), corners.size() * sizeof(GBufferVertex));

  // One uniform slice and descriptor set per primitive.
  const uint32_t prims = static_cast<uint32_t>(std::max<size_t>(1, mesh.primitives.size()));
  const VkDeviceSize align =
      std::max<VkDeviceSize>(16, ctx.properties().limits.minUniformBufferOffsetAlignment);
  const VkDeviceSize stride = (sizeof(GBufferDraw) + align - 1) / align * align;
  ASSIGN_OR_RETURN(r.uniforms,
                   gpu::Buffer::Create(ctx, stride * prims, VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT));
  ASSIGN_OR_RETURN(r.pool, gpu::DescriptorPool::Create(
                               ctx, prims,
                               {{VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, prims},
                                {VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 2 * prims}}));
  for (size_t i = 0; i < mesh.primitives.size(); ++i) {
    const Material* m = i < materials.size() ? materials[i] : nullptr;
    const GBufferDraw draw = DrawData(model, m);
    r.uniforms.Upload(&draw, sizeof(draw), stride * i);
    ASSIGN_OR_RETURN(const gpu::Image* base,
                     cache.Get(ctx, m ? m->base_color_texture.hash : "", textures));
    ASSIGN_OR_RETURN(const gpu::Image* emissive,
                     cache.Get(ctx, m ? m->emissive_texture.hash : "", textures));
    ASSIGN_OR_RETURN(VkDescriptorSet set, r.pool.Allocate(layout_));
    gpu::DescriptorWriter(set)
        .BindBuffer(0, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, r.uniforms.handle(), stride * i,
                    sizeof(GBufferDraw))
        .BindImage(1, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, base->view(), cache.sampler(),
                   VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL)
        .BindImage(2, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, emissive->view(), cache.sampler(),
                   VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL)
        .Update(ctx);
    r.sets.push_back(set);
  }
  return r;
}

void GBufferPass::Record(VkCommandBuffer cmd, const MeshData& mesh, const DrawResources& r,
                         const GBuffer& target) const {
  const gpu::Image* images[4] = {&target.position, &target.normal, &target.albedo,
                                 &target.emission};
  const uint32_t w = target.position.width(), h = target.position.height();
  VkRenderingAttachmentInfo attachments[4];
  for (int i = 0; i < 4; ++i) {
    gpu::ImageBarrier(cmd, *images[i], VK_IMAGE_LAYOUT_UNDEFINED,
                      VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, VK_PIPELINE_STAGE_2_NONE,
                      VK_ACCESS_2_NONE, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                      VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT);
    attachments[i] = ClearedAttachment(*images[i]);
  }
  VkRenderingInfo rendering{};
  rendering.sType = VK_STRUCTURE_TYPE_RENDERING_INFO;
  rendering.renderArea = {{0, 0}, {w, h}};
  rendering.layerCount = 1;
  rendering.colorAttachmentCount = 4;
  rendering.pColorAttachments = attachments;
  vkCmdBeginRendering(cmd, &rendering);
  vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipeline_.handle());
  // The whole raster's viewport, shifted so this chunk's samples land on the images.
  const glm::ivec2 extent = target.extent.x > 0 ? target.extent : glm::ivec2(w, h);
  const VkViewport viewport{static_cast<float>(-target.origin.x),
                            static_cast<float>(-target.origin.y),
                            static_cast<float>(extent.x),
                            static_cast<float>(extent.y),
                            0.0f,
                            1.0f};
  const VkRect2D scissor{{0, 0}, {w, h}};
  vkCmdSetViewport(cmd, 0, 1, &viewport);
  vkCmdSetScissor(cmd, 0, 1, &scissor);
  const VkBuffer vb = r.vertices.handle();
  const VkDeviceSize offset = 0;
  vkCmdBindVertexBuffers(cmd, 0, 1, &vb, &offset);
  for (size_t i = 0; i < r.sets.size(); ++i) {
    const MeshPrimitiveRange& range = mesh.primitives[i];
    if (range.index_count == 0) continue;
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipeline_.layout(), 0, 1,
                            &r.sets[i], 0, nullptr);
    vkCmdDraw(cmd, range.index_count, 1, range.first_index, 0);  // corners follow indices
  }
  vkCmdEndRendering(cmd);
  for (const gpu::Image* image : images) {
    gpu::ImageBarrier(cmd, *image, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL,
                      VK_IMAGE_LAYOUT_GENERAL, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                      VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT,
                      VK_PIPELINE_STAGE_2_COMPUTE_SHADER_BIT, VK_ACCESS_2_SHADER_STORAGE_READ_BIT);
  }
}

absl::Status GBufferPass::Run(const gpu::Context& ctx, const Model& model, const MeshData& mesh,
                              const std::vector<const Material*>& materials,
                              const std::map<std::string, Image8>& textures, TextureCache& cache,
                              GBuffer& target) const {
  ASSIGN_OR_RETURN(const DrawResources resources,
                   Prepare(ctx, model, mesh, materials, textures, cache));
  return ctx.Submit(absl::StrCat("G-buffer of model '", model.id, "'"),
                    [&](VkCommandBuffer cmd) { Record(cmd, mesh, resources, target); });
}

}  // namespace cloudgi
