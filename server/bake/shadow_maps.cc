#include "server/bake/shadow_maps.h"

#include <algorithm>
#include <cmath>
#include <glm/gtc/matrix_transform.hpp>
#include <utility>

#include "absl/strings/str_cat.h"
#include "cloudgi_shaders.h"
#include "common/status_macros.h"
#include "server/gpu/commands.h"

namespace cloudgi {
namespace {

constexpr VkFormat kDistanceFormat = VK_FORMAT_R32_SFLOAT;
constexpr VkFormat kDepthFormat = VK_FORMAT_D32_SFLOAT;
constexpr float kNearDistance = 0.005f;  // metres: casters nearer the light than this are clipped
constexpr float kNothing = 1e30f;        // distance stored where no caster was drawn

struct ShadowPush {
  glm::mat4 view_proj;
  glm::vec4 light;  // xyz position, w = far distance
};

float NearestDistance(const glm::vec3& p, const Bounds& b) {
  return glm::length(glm::clamp(p, b.lo, b.hi) - p);
}

float FarthestDistance(const glm::vec3& p, const Bounds& b) {
  return glm::length(glm::max(glm::abs(b.lo - p), glm::abs(b.hi - p)));
}

// Cube faces +X -X +Y -Y +Z -Z: forward and up. With a 90-degree square frustum each face sees
// exactly the directions whose major axis is its forward (what FaceOf in the shader assumes).
constexpr glm::vec3 kCubeForward[6] = {{1, 0, 0},  {-1, 0, 0}, {0, 1, 0},
                                       {0, -1, 0}, {0, 0, 1},  {0, 0, -1}};
constexpr glm::vec3 kCubeUp[6] = {{0, -1, 0}, {0, -1, 0}, {0, 0, 1},
                                  {0, 0, -1}, {0, -1, 0}, {0, -1, 0}};

void FillViews(const Light& light, float tan_half, ShadowPlan& plan) {
  const glm::mat4 proj = glm::perspectiveRH_ZO(2.0f * std::atan(tan_half), 1.0f, plan.near_distance,
                                               plan.far_distance);
  for (int f = 0; f < plan.faces; ++f) {
    glm::vec3 forward = kCubeForward[f], up = kCubeUp[f];
    if (plan.faces == 1) {
      forward = glm::normalize(light.direction);
      up = std::abs(forward.y) < 0.9f ? glm::vec3(0, 1, 0) : glm::vec3(1, 0, 0);
    }
    const glm::mat4 vp = proj * glm::lookAtRH(light.position, light.position + forward, up);
    plan.view.view_proj[f] = vp;
    plan.view.inv_view_proj[f] = glm::inverse(vp);
  }
  plan.view.params = glm::vec4(static_cast<float>(plan.faces), static_cast<float>(plan.resolution),
                               light.source_size, 2.0f * tan_half / plan.resolution);
}

}  // namespace

int ShadowResolution(double tan_half_fov, double far, double density, int max_resolution) {
  double res = 2.0 * tan_half_fov * far * density * kShadowOversample;
  if (!std::isfinite(res)) res = max_resolution;
  res = std::min(res, static_cast<double>(max_resolution));
  const int rounded = (static_cast<int>(std::ceil(res)) + 63) / 64 * 64;
  return std::clamp(rounded, kMinShadowResolution, max_resolution);
}

ShadowPlan PlanShadow(const Light& light, const std::vector<ModelExtent>& models) {
  ShadowPlan plan;
  plan.light_id = light.id;
  if (light.type == LightType::kDirectional || !light.casts_shadows) return plan;
  const auto in_range = [&](const Bounds& b) {
    return light.range <= 0 || NearestDistance(light.position, b) < light.range;
  };
  // The receiver needing the most texels: the largest distance x density product.
  double need = 0, far = 0;
  bool receivers = false;
  for (const ModelExtent& m : models) {
    if (!in_range(m.bounds)) continue;
    receivers = true;
    double d = FarthestDistance(light.position, m.bounds);
    far = std::max(far, d);
    if (light.range > 0) d = std::min(d, static_cast<double>(light.range));
    need = std::max(need, d * m.density);
    if (m.model->casts_shadows) plan.casters.push_back(m.model->id);
  }
  if (!receivers || plan.casters.empty()) {
    plan.casters.clear();
    return plan;
  }
  if (light.range > 0) far = std::min(far, static_cast<double>(light.range));
  const bool spot = light.type == LightType::kSpot && light.outer_cone_angle <= kMaxSpotHalfAngle;
  // The spot frustum is a little wider than the cone so PCF taps at its rim stay inside.
  const float tan_half = spot ? std::tan(light.outer_cone_angle * 1.05f + 0.02f) : 1.0f;
  plan.faces = spot ? 1 : 6;
  plan.resolution = ShadowResolution(tan_half, need, 1.0,
                                     spot ? kMaxSpotShadowResolution : kMaxCubeShadowResolution);
  plan.near_distance = kNearDistance;
  plan.far_distance = static_cast<float>(far) * 1.01f + 0.01f;
  FillViews(light, tan_half, plan);
  return plan;
}

std::vector<std::string> FitShadowBudget(std::vector<ShadowPlan>& plans, int64_t budget) {
  const auto total = [&] {
    int64_t texels = 0;
    for (const ShadowPlan& p : plans) texels += int64_t{p.faces} * p.resolution * p.resolution;
    return texels;
  };
  bool shrunk = true;
  while (total() > budget && shrunk) {
    shrunk = false;
    for (ShadowPlan& p : plans) {
      const int halved = std::max(kMinShadowResolution, (p.resolution / 2 + 63) / 64 * 64);
      if (halved == p.resolution) continue;
      p.view.params.w *= static_cast<float>(p.resolution) / static_cast<float>(halved);
      p.resolution = halved;
      p.view.params.y = static_cast<float>(halved);
      shrunk = true;
    }
  }
  std::vector<std::string> dropped;
  while (total() > budget && !plans.empty()) {
    dropped.insert(dropped.begin(), plans.back().light_id);
    plans.pop_back();
  }
  return dropped;
}

absl::StatusOr<ShadowMapPass> ShadowMapPass::Create(const gpu::Context& ctx) {
  ShadowMapPass p;
  ASSIGN_OR_RETURN(
      p.vertex_, gpu::ShaderModule::Create(ctx, spv::kSpv_shadow_vert, spv::kSpv_shadow_vert_words,
                                           "shadow.vert"));
  ASSIGN_OR_RETURN(p.fragment_,
                   gpu::ShaderModule::Create(ctx, spv::kSpv_shadow_frag,
                                             spv::kSpv_shadow_frag_words, "shadow.frag"));
  gpu::GraphicsPipelineDesc desc;
  desc.vertex = &p.vertex_;
  desc.fragment = &p.fragment_;
  desc.vertex_bindings = {{0, sizeof(glm::vec3), VK_VERTEX_INPUT_RATE_VERTEX}};
  desc.vertex_attributes = {{0, 0, VK_FORMAT_R32G32B32_SFLOAT, 0}};
  desc.color_formats = {kDistanceFormat};
  desc.depth_format = kDepthFormat;
  desc.push_constant_bytes = sizeof(ShadowPush);
  ASSIGN_OR_RETURN(p.pipeline_, gpu::GraphicsPipeline::Create(ctx, desc));
  return p;
}

namespace {

struct CasterGeometry {
  gpu::Buffer vertices;  // world-space triangle corners (vec3, metres) of every caster
  std::map<std::string, std::pair<uint32_t, uint32_t>> ranges;  // model id -> first, count
};

absl::StatusOr<CasterGeometry> BuildCasters(const gpu::Context& ctx,
                                            const std::map<std::string, MeshData>& meshes,
                                            const std::vector<ModelExtent>& models) {
  std::vector<glm::vec3> corners;
  CasterGeometry g;
  for (const ModelExtent& m : models) {
    if (!m.model->casts_shadows) continue;
    const MeshData& mesh = meshes.at(m.model->mesh.hash);
    const uint32_t first = static_cast<uint32_t>(corners.size());
    for (size_t i = 0; i + 2 < mesh.indices.size(); i += 3) {
      for (size_t k = 0; k < 3; ++k) {
        corners.push_back(
            glm::vec3(m.model->world * glm::vec4(mesh.positions[mesh.indices[i + k]], 1.0f)));
      }
    }
    g.ranges[m.model->id] = {first, static_cast<uint32_t>(corners.size()) - first};
  }
  const VkDeviceSize bytes = std::max<size_t>(1, corners.size()) * sizeof(glm::vec3);
  ASSIGN_OR_RETURN(g.vertices, gpu::Buffer::Create(ctx, bytes, VK_BUFFER_USAGE_VERTEX_BUFFER_BIT));
  g.vertices.Upload(corners.data(), corners.size() * sizeof(glm::vec3));
  return g;
}

VkRenderingAttachmentInfo Attachment(const gpu::Image& image, VkImageLayout layout,
                                     VkClearValue clear) {
  VkRenderingAttachmentInfo a{};
  a.sType = VK_STRUCTURE_TYPE_RENDERING_ATTACHMENT_INFO;
  a.imageView = image.view();
  a.imageLayout = layout;
  a.loadOp = VK_ATTACHMENT_LOAD_OP_CLEAR;
  a.storeOp = VK_ATTACHMENT_STORE_OP_STORE;
  a.clearValue = clear;
  return a;
}

}  // namespace

absl::StatusOr<ShadowMapPass::Maps> ShadowMapPass::Render(
    const gpu::Context& ctx, const Scene& scene, const std::map<std::string, MeshData>& meshes,
    const std::vector<ModelExtent>& models) const {
  Maps out;
  std::vector<ShadowPlan> plans;
  for (const auto& [id, light] : scene.lights) {
    ShadowPlan plan = PlanShadow(light, models);
    if (plan.faces > 0) plans.push_back(std::move(plan));
  }
  out.over_budget = FitShadowBudget(plans, kShadowTexelBudget);
  for (ShadowPlan& plan : plans) {
    out.by_light[plan.light_id] = out.maps.size();
    out.maps.push_back({std::move(plan), gpu::Image()});
  }
  const VkDeviceSize view_bytes = std::max<size_t>(1, out.maps.size()) * sizeof(GpuShadowView);
  ASSIGN_OR_RETURN(out.views,
                   gpu::Buffer::Create(ctx, view_bytes, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT));
  if (out.maps.empty()) return out;
  ASSIGN_OR_RETURN(const CasterGeometry casters, BuildCasters(ctx, meshes, models));
  for (size_t i = 0; i < out.maps.size(); ++i) {
    Map& map = out.maps[i];
    const ShadowPlan& plan = map.plan;
    out.views.Upload(&plan.view, sizeof(GpuShadowView), i * sizeof(GpuShadowView));
    const uint32_t res = static_cast<uint32_t>(plan.resolution);
    const uint32_t width = res * static_cast<uint32_t>(plan.faces);
    ASSIGN_OR_RETURN(map.distance, gpu::Image::Create(ctx, width, res, kDistanceFormat,
                                                      VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT |
                                                          VK_IMAGE_USAGE_STORAGE_BIT));
    ASSIGN_OR_RETURN(const gpu::Image depth,
                     gpu::Image::Create(ctx, width, res, kDepthFormat,
                                        VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT));
    const Light& light = scene.lights.at(plan.light_id);
    RETURN_IF_ERROR(ctx.Submit(absl::StrCat("shadow map of light '", plan.light_id, "'"),
                               [&](VkCommandBuffer cmd) {
                                 Record(cmd, plan, light.position, casters.vertices.handle(),
                                        casters.ranges, map.distance, depth);
                               }));
  }
  return out;
}

void ShadowMapPass::Record(VkCommandBuffer cmd, const ShadowPlan& plan, const glm::vec3& light,
                           VkBuffer vertices,
                           const std::map<std::string, std::pair<uint32_t, uint32_t>>& ranges,
                           const gpu::Image& distance, const gpu::Image& depth) const {
  gpu::ImageBarrier(cmd, distance, VK_IMAGE_LAYOUT_UNDEFINED,
                    VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, VK_PIPELINE_STAGE_2_NONE,
                    VK_ACCESS_2_NONE, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                    VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT);
  const VkPipelineStageFlags2 tests =
      VK_PIPELINE_STAGE_2_EARLY_FRAGMENT_TESTS_BIT | VK_PIPELINE_STAGE_2_LATE_FRAGMENT_TESTS_BIT;
  gpu::ImageBarrier(cmd, depth, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_DEPTH_ATTACHMENT_OPTIMAL,
                    VK_PIPELINE_STAGE_2_NONE, VK_ACCESS_2_NONE, tests,
                    VK_ACCESS_2_DEPTH_STENCIL_ATTACHMENT_READ_BIT |
                        VK_ACCESS_2_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT);
  VkClearValue far_colour{}, far_depth{};
  far_colour.color = {{kNothing, 0.0f, 0.0f, 0.0f}};
  far_depth.depthStencil = {1.0f, 0};
  const VkRenderingAttachmentInfo colour_attachment =
      Attachment(distance, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, far_colour);
  VkRenderingAttachmentInfo depth_attachment =
      Attachment(depth, VK_IMAGE_LAYOUT_DEPTH_ATTACHMENT_OPTIMAL, far_depth);
  depth_attachment.storeOp = VK_ATTACHMENT_STORE_OP_DONT_CARE;
  const uint32_t res = static_cast<uint32_t>(plan.resolution);
  VkRenderingInfo rendering{};
  rendering.sType = VK_STRUCTURE_TYPE_RENDERING_INFO;
  rendering.renderArea = {{0, 0}, {distance.width(), distance.height()}};
  rendering.layerCount = 1;
  rendering.colorAttachmentCount = 1;
  rendering.pColorAttachments = &colour_attachment;
  rendering.pDepthAttachment = &depth_attachment;
  vkCmdBeginRendering(cmd, &rendering);
  vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipeline_.handle());
  const VkDeviceSize offset = 0;
  vkCmdBindVertexBuffers(cmd, 0, 1, &vertices, &offset);
  for (int f = 0; f < plan.faces; ++f) {
    // Each face has its own viewport: clipping to the face frustum keeps faces apart.
    const VkViewport viewport{static_cast<float>(res * f), 0.0f, static_cast<float>(res),
                              static_cast<float>(res),     0.0f, 1.0f};
    const VkRect2D scissor{{static_cast<int32_t>(res * f), 0}, {res, res}};
    vkCmdSetViewport(cmd, 0, 1, &viewport);
    vkCmdSetScissor(cmd, 0, 1, &scissor);
    const ShadowPush push{plan.view.view_proj[f], glm::vec4(light, plan.far_distance)};
    vkCmdPushConstants(cmd, pipeline_.layout(),
                       VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0, sizeof(push),
                       &push);
    for (const std::string& id : plan.casters) {
      const auto& [first, count] = ranges.at(id);
      if (count > 0) vkCmdDraw(cmd, count, 1, first, 0);
    }
  }
  vkCmdEndRendering(cmd);
  gpu::ImageBarrier(cmd, distance, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL,
                    VK_IMAGE_LAYOUT_GENERAL, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                    VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT, VK_PIPELINE_STAGE_2_COMPUTE_SHADER_BIT,
                    VK_ACCESS_2_SHADER_STORAGE_READ_BIT);
}

}  // namespace cloudgi
