// SunShadowPass's mask (sun_shadow.h): the sun's visibility at every G-buffer sample of a model,
// from the chunks of its footprint in the map (SunMaskGridFor), by sun_mask.comp. Each chunk's
// region is uploaded in turn, and its dispatch runs over the whole G-buffer; with more than
// kUnbinnedChunks, a first dispatch writes "lit" everywhere and finds, for each chunk, the
// rectangle of samples that project into it, and each chunk's dispatch runs over that alone. A
// chunk is at most kSunMaskRegion texels on a side, so a mask holds at most kSunMaskChunkBytes
// of the map however large the model; binned, a chunk no sample projects into is neither read
// nor run.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "absl/strings/str_cat.h"
#include "cloudgi_shaders.h"
#include "common/status_macros.h"
#include "server/bake/direct_light_pass.h"
#include "server/bake/sun_shadow.h"
#include "server/gpu/commands.h"

namespace cloudgi {
namespace {

// Up to this many chunks each runs over the whole G-buffer; beyond, the samples are binned
// first. Binning costs a dispatch and a read-back (two submissions), a chunk over the whole
// G-buffer one early exit per sample it does not own: with 512² chunks, binning every footprint
// of two chunks or more made the 1 km² city's direct light 9–22 % slower (its towers).
constexpr size_t kUnbinnedChunks = 4;

// std430/push mirror of Push in shaders/sun_mask.comp.
struct SunMaskPush {
  glm::vec4 axis_u;  // u (texels) = dot(xyz, p) + w
  glm::vec4 axis_v;
  glm::vec4 axis_z;     // depth (m) = dot(xyz, p) + w
  glm::vec4 params;     // x = texel (m), y = tan(source radius)
  glm::ivec4 region;    // uploaded cache region: origin x, y; size x, y (map texels)
  glm::ivec4 core;      // samples projecting into [x0, x1) x [y0, y1) are computed here
  glm::ivec2 size;      // G-buffer size
  glm::ivec2 base;      // the first sample of the dispatch's rectangle
  glm::ivec2 origin;    // the G-buffer chunk's first sample in the model's raster
  int32_t supersample;  // G-buffer samples per texel per axis
  int32_t mode;  // 0: a chunk; 1: the binning (region = the grid's origin, step, columns; core =
                 // its end, rows); 2: the first of a few chunks, or no chunk: also writes "lit"
};
static_assert(sizeof(SunMaskPush) == 128);  // Vulkan's least maxPushConstantsSize

VkDescriptorSetLayoutBinding Binding(uint32_t b, VkDescriptorType type) {
  return VkDescriptorSetLayoutBinding{b, type, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr};
}

}  // namespace

absl::Status SunShadowPass::CreateMask(const gpu::Context& ctx) {
  ASSIGN_OR_RETURN(layout_, gpu::DescriptorSetLayout::Create(
                                ctx, {Binding(0, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE),
                                      Binding(1, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE),
                                      Binding(2, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE),
                                      Binding(3, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER),
                                      Binding(4, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER)}));
  ASSIGN_OR_RETURN(shader_,
                   gpu::ShaderModule::Create(ctx, spv::kSpv_sun_mask_comp,
                                             spv::kSpv_sun_mask_comp_words, "sun_mask.comp"));
  ASSIGN_OR_RETURN(pipeline_, gpu::ComputePipeline::Create(ctx, shader_, {layout_.handle()},
                                                           sizeof(SunMaskPush)));
  // The binning reads no region, and an unbinned mask no rectangles, but every descriptor the
  // shader uses must be valid.
  ASSIGN_OR_RETURN(no_region_,
                   gpu::Buffer::Create(ctx, sizeof(float), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT));
  const float nothing = 1e30f;
  no_region_.Upload(&nothing, sizeof(nothing));
  ASSIGN_OR_RETURN(
      no_rects_, gpu::Buffer::Create(ctx, sizeof(glm::ivec4), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT));
  return absl::OkStatus();
}

absl::StatusOr<gpu::Image> SunShadowPass::Mask(const gpu::Context& ctx, absl::string_view what,
                                               const SunShadowMap& map, const Bounds& bounds,
                                               const GBuffer& gbuffer) const {
  const SunShadowPlan& p = map.plan;
  const uint32_t w = gbuffer.position.width(), h = gbuffer.position.height();
  ASSIGN_OR_RETURN(gpu::Image mask, gpu::Image::Create(ctx, w, h, VK_FORMAT_R32_SFLOAT,
                                                       VK_IMAGE_USAGE_STORAGE_BIT |
                                                           VK_IMAGE_USAGE_TRANSFER_SRC_BIT));
  SunMaskPush push{};
  const float inv = static_cast<float>(1.0 / p.texel);
  push.axis_u = glm::vec4(p.right * inv, static_cast<float>(-p.origin.x / p.texel));
  push.axis_v = glm::vec4(p.up * inv, static_cast<float>(-p.origin.y / p.texel));
  push.axis_z = glm::vec4(p.forward, static_cast<float>(-p.depth_origin));
  push.params = glm::vec4(static_cast<float>(p.texel), std::tan(p.source_radius), 0, 0);
  push.size = glm::ivec2(static_cast<int>(w), static_cast<int>(h));
  push.supersample = gbuffer.supersample;
  push.origin = gbuffer.origin;
  const SunMaskGrid grid = SunMaskGridFor(p, bounds);
  const bool binned = grid.chunks.size() > kUnbinnedChunks;
  // Binned: per chunk, the rectangle of its samples; x0 > x1: none (the binning only lowers x0,
  // y0 and raises x1, y1). Otherwise the shader writes none, and binds the pass's stand-in.
  std::vector<glm::ivec4> rects(
      binned ? grid.chunks.size() : 0,
      glm::ivec4(std::numeric_limits<int32_t>::max(), std::numeric_limits<int32_t>::max(), 0, 0));
  const VkDeviceSize rect_bytes = rects.size() * sizeof(glm::ivec4);
  gpu::Buffer binned_rects;
  if (binned) {
    ASSIGN_OR_RETURN(binned_rects,
                     gpu::Buffer::Create(ctx, rect_bytes, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT));
    binned_rects.Upload(rects.data(), rect_bytes);
  }
  const gpu::Buffer& rect_buffer = binned ? binned_rects : no_rects_;
  // One dispatch over `groups` with `region` as the map texels it reads. `first`: the first of
  // the mask, which leaves it in GENERAL; with `to_host` the rectangles are then read back.
  const auto dispatch = [&](const gpu::Buffer& region, glm::uvec2 groups, bool first,
                            bool to_host) -> absl::Status {
    ASSIGN_OR_RETURN(const gpu::DescriptorPool pool,
                     gpu::DescriptorPool::Create(ctx, 1,
                                                 {{VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, 3},
                                                  {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 2}}));
    ASSIGN_OR_RETURN(const VkDescriptorSet set, pool.Allocate(layout_));
    gpu::DescriptorWriter(set)
        .BindImage(0, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, gbuffer.position.view(), VK_NULL_HANDLE,
                   VK_IMAGE_LAYOUT_GENERAL)
        .BindImage(1, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, gbuffer.normal.view(), VK_NULL_HANDLE,
                   VK_IMAGE_LAYOUT_GENERAL)
        .BindImage(2, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, mask.view(), VK_NULL_HANDLE,
                   VK_IMAGE_LAYOUT_GENERAL)
        .BindBuffer(3, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, region.handle())
        .BindBuffer(4, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, rect_buffer.handle())
        .Update(ctx);
    return ctx.Submit(absl::StrCat("sun shadow mask of ", what), [&](VkCommandBuffer cmd) {
      if (first) {
        gpu::DiscardToGeneral(cmd, mask);
      } else {
        gpu::ComputeToComputeBarrier(cmd);
      }
      vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_.handle());
      vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_.layout(), 0, 1, &set,
                              0, nullptr);
      vkCmdPushConstants(cmd, pipeline_.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(push),
                         &push);
      vkCmdDispatch(cmd, groups.x, groups.y, 1);
      if (to_host) gpu::ComputeToHostBarrier(cmd);
    });
  };
  const glm::uvec2 whole(Groups(w), Groups(h));
  // Many chunks: every sample lit, and the chunks' rectangles, over the whole G-buffer.
  if (binned) {
    push.region = glm::ivec4(grid.origin, grid.step, grid.columns);
    push.core = glm::ivec4(grid.end, grid.rows, 0);
    push.mode = 1;
    RETURN_IF_ERROR(dispatch(no_region_, whole, true, true));
    binned_rects.Download(rects.data(), rect_bytes);
  } else if (grid.chunks.empty()) {  // nothing projects into the map: all lit
    push.region = glm::ivec4(0, 0, 1, 1);
    push.core = glm::ivec4(0);
    push.mode = 2;
    RETURN_IF_ERROR(dispatch(no_region_, whole, true, false));
  }
  // Each chunk that has samples, from its region of the map: over its rectangle, or over the whole
  // G-buffer, the first of them also writing "lit" to the samples outside its core. The map's
  // texels go straight into the buffer the shader reads (host memory on lavapipe), where a host
  // copy, a staging buffer and an image had held them three times.
  for (size_t c = 0; c < grid.chunks.size(); ++c) {
    const SunMaskChunk& chunk = grid.chunks[c];
    const glm::ivec4 rect = binned ? rects[c] : glm::ivec4(0);
    if (binned && (rect.x >= rect.z || rect.y >= rect.w)) continue;
    const VkDeviceSize bytes = VkDeviceSize{static_cast<uint32_t>(chunk.region.z)} *
                               static_cast<uint32_t>(chunk.region.w) * sizeof(float);
    ASSIGN_OR_RETURN(gpu::Buffer region,
                     gpu::Buffer::Create(ctx, bytes, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT));
    RETURN_IF_ERROR(map.depth.Read(chunk.region.x, chunk.region.y, chunk.region.z, chunk.region.w,
                                   static_cast<float*>(region.mapped())));
    push.region = chunk.region;
    push.core = chunk.core;
    const bool first = !binned && c == 0;
    push.mode = first ? 2 : 0;
    push.base = binned ? glm::ivec2(rect) : glm::ivec2(0);
    const glm::uvec2 groups = binned ? glm::uvec2(Groups(static_cast<uint32_t>(rect.z - rect.x)),
                                                  Groups(static_cast<uint32_t>(rect.w - rect.y)))
                                     : whole;
    RETURN_IF_ERROR(dispatch(region, groups, first, false));
  }
  return mask;
}

}  // namespace cloudgi
