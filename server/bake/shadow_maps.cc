#include "server/bake/shadow_maps.h"

#include <algorithm>
#include <cmath>
#include <glm/gtc/matrix_transform.hpp>
#include <utility>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "cloudgi_shaders.h"
#include "common/check.h"
#include "common/status_macros.h"
#include "server/bake/canon.h"
#include "server/gpu/commands.h"

namespace cloudgi {
namespace {

constexpr VkFormat kDistanceFormat = VK_FORMAT_R32_SFLOAT;
constexpr VkFormat kDepthFormat = VK_FORMAT_D32_SFLOAT;
constexpr float kNearDistance = 0.005f;  // metres: casters nearer the light than this are clipped
constexpr float kNothing = 1e30f;        // distance stored where no caster was drawn

// Mirrors the push block of shaders/shadow.vert and shadow.frag.
struct ShadowPush {
  glm::mat4 view_proj;
  glm::vec4 light;     // xyz origin, w = far distance
  glm::vec4 sun;       // xyz travel direction, w = 1 for a planar (sun) distance
  glm::vec4 material;  // CasterDraw::material
};
static_assert(sizeof(ShadowPush) == 112);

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
  for (size_t i = 0; i < models.size(); ++i) {
    const ModelExtent& m = models[i];
    if (!in_range(m.bounds)) continue;
    receivers = true;
    double d = FarthestDistance(light.position, m.bounds);
    far = std::max(far, d);
    if (light.range > 0) d = std::min(d, static_cast<double>(light.range));
    need = std::max(need, d * m.density);
    if (m.model->casts_shadows) plan.casters.push_back(static_cast<uint32_t>(i));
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
  ASSIGN_OR_RETURN(p.layout_, gpu::DescriptorSetLayout::Create(
                                  ctx, {{0, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 1,
                                         VK_SHADER_STAGE_FRAGMENT_BIT, nullptr}}));
  ASSIGN_OR_RETURN(
      p.vertex_, gpu::ShaderModule::Create(ctx, spv::kSpv_shadow_vert, spv::kSpv_shadow_vert_words,
                                           "shadow.vert"));
  ASSIGN_OR_RETURN(p.fragment_,
                   gpu::ShaderModule::Create(ctx, spv::kSpv_shadow_frag,
                                             spv::kSpv_shadow_frag_words, "shadow.frag"));
  gpu::GraphicsPipelineDesc desc;
  desc.vertex = &p.vertex_;
  desc.fragment = &p.fragment_;
  desc.vertex_bindings = {{0, sizeof(CasterVertex), VK_VERTEX_INPUT_RATE_VERTEX}};
  desc.vertex_attributes = {{0, 0, VK_FORMAT_R32G32B32_SFLOAT, offsetof(CasterVertex, world)},
                            {1, 0, VK_FORMAT_R32G32_SFLOAT, offsetof(CasterVertex, uv)}};
  desc.color_formats = {kDistanceFormat};
  desc.depth_format = kDepthFormat;
  desc.sets = {p.layout_.handle()};
  desc.push_constant_bytes = sizeof(ShadowPush);
  ASSIGN_OR_RETURN(p.pipeline_, gpu::GraphicsPipeline::Create(ctx, desc));
  return p;
}

namespace {

// Appends the world-space corners of triangles [first_index, first_index + count) of `mesh`,
// with texcoord set `texcoord` (0 or 1; zero when the mesh lacks it).
void AppendCorners(const Model& model, const MeshData& mesh, uint32_t first_index,
                   uint32_t index_count, int texcoord, std::vector<CasterVertex>* out) {
  const std::vector<glm::vec2>& uvs = texcoord == 1 ? mesh.uv1 : mesh.uv0;
  for (uint32_t i = first_index; i < first_index + index_count; ++i) {
    const uint32_t v = mesh.indices[i];
    out->push_back({glm::vec3(model.world * glm::vec4(mesh.positions[v], 1.0f)),
                    v < uvs.size() ? uvs[v] : glm::vec2(0.0f)});
  }
}

const Material* MaterialOf(const Scene& scene, const Model& model, size_t primitive) {
  if (primitive >= model.material_ids.size() || model.material_ids[primitive].empty()) {
    return nullptr;
  }
  const auto it = scene.materials.find(model.material_ids[primitive]);
  return it == scene.materials.end() ? nullptr : &it->second;
}

// A primitive without a material is drawn as opaque.
bool IsOpaque(const Material* material) {
  return material == nullptr || material->alpha_mode == AlphaMode::kOpaque;
}

}  // namespace

absl::StatusOr<CasterGeometry> ShadowMapPass::BuildCasters(
    const gpu::Context& ctx, const BakeInput& input, TextureCache& cache,
    const std::vector<ModelExtent>& models) const {
  const Scene& scene = input.scene;
  CasterGeometry g;
  g.input = &input;
  // One set per distinct base colour texture ("" = white, for opaque draws): at most one per
  // textured material and the white one.
  std::map<std::string, VkDescriptorSet> sets;
  uint32_t set_count = 1;
  for (const auto& [id, material] : scene.materials) {
    set_count += !material.base_color_texture.empty();
  }
  ASSIGN_OR_RETURN(g.pool,
                   gpu::DescriptorPool::Create(
                       ctx, set_count, {{VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, set_count}}));
  const auto set_for = [&](const std::string& hash) -> absl::StatusOr<VkDescriptorSet> {
    if (const auto it = sets.find(hash); it != sets.end()) return it->second;
    ASSIGN_OR_RETURN(const gpu::Image* image, cache.Get(ctx, hash, input.textures));
    ASSIGN_OR_RETURN(const VkDescriptorSet set, g.pool.Allocate(layout_));
    gpu::DescriptorWriter(set)
        .BindImage(0, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, image->view(), cache.sampler(),
                   VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL)
        .Update(ctx);
    return sets[hash] = set;
  };
  g.models.resize(models.size());
  for (size_t i = 0; i < models.size(); ++i) {
    const ModelExtent& m = models[i];
    if (!m.model->casts_shadows) continue;
    ASSIGN_OR_RETURN(const std::shared_ptr<const MeshData> held, MeshOf(input, *m.model));
    const MeshData& mesh = *held;
    CasterModel& caster = g.models[i];
    caster.model = m.model;
    const std::string key = absl::HexStringToBytes(CasterKey(*m.model, scene));
    CHECK(key.size() == caster.key.size());  // a SHA-256
    std::copy(key.begin(), key.end(), caster.key.begin());
    // Opaque primitives first, as one draw.
    CasterDraw opaque;
    ASSIGN_OR_RETURN(opaque.set, set_for(""));
    bool any_opaque = false;
    for (size_t p = 0; p < mesh.primitives.size(); ++p) {
      if (IsOpaque(MaterialOf(scene, *m.model, p))) {
        any_opaque = any_opaque || mesh.primitives[p].index_count > 0;
      }
    }
    if (any_opaque) caster.draws.push_back(opaque);
    for (size_t p = 0; p < mesh.primitives.size(); ++p) {
      const Material* mat = MaterialOf(scene, *m.model, p);
      if (IsOpaque(mat) || mesh.primitives[p].index_count == 0) continue;
      CasterDraw d;
      d.primitive = static_cast<int32_t>(p);
      d.texcoord = mat->base_color_texcoord;
      const bool textured = !mat->base_color_texture.empty();
      d.material = glm::vec4(mat->base_color_factor.a, static_cast<float>(mat->alpha_mode),
                             mat->alpha_cutoff, textured ? 1.0f : 0.0f);
      ASSIGN_OR_RETURN(d.set, set_for(textured ? mat->base_color_texture.hash : ""));
      caster.draws.push_back(d);
    }
  }
  return g;
}

std::string CasterGeometry::KeyOf(uint32_t index) const {
  if (index >= models.size() || !models[index].model) return "";
  const std::array<uint8_t, 32>& key = models[index].key;
  return absl::BytesToHexString(
      absl::string_view(reinterpret_cast<const char*>(key.data()), key.size()));
}

void CasterBatch::Clear() {
  corners_.clear();
  draws_.clear();
  lists_.clear();
}

absl::StatusOr<size_t> CasterBatch::Add(const CasterGeometry& geometry,
                                        const std::vector<uint32_t>& casters) {
  const size_t first_draw = draws_.size();
  for (const uint32_t index : casters) {
    if (index >= geometry.models.size() || !geometry.models[index].model) continue;
    const CasterModel& caster = geometry.models[index];
    const Model& model = *caster.model;
    ASSIGN_OR_RETURN(const std::shared_ptr<const MeshData> held, MeshOf(*geometry.input, model));
    const MeshData& mesh = *held;
    for (const CasterDraw& d : caster.draws) {
      Draw draw{static_cast<uint32_t>(corners_.size()), 0, d.material, d.set};
      for (size_t p = 0; p < mesh.primitives.size(); ++p) {
        if (d.primitive >= 0 ? p != static_cast<size_t>(d.primitive)
                             : !IsOpaque(MaterialOf(geometry.input->scene, model, p))) {
          continue;
        }
        AppendCorners(model, mesh, mesh.primitives[p].first_index, mesh.primitives[p].index_count,
                      d.texcoord, &corners_);
      }
      draw.count = static_cast<uint32_t>(corners_.size()) - draw.first;
      draws_.push_back(draw);
    }
  }
  lists_.emplace_back(first_draw, draws_.size());
  return lists_.size() - 1;
}

absl::Status CasterBatch::Upload(const gpu::Context& ctx) {
  const VkDeviceSize bytes = std::max<size_t>(1, corners_.size()) * sizeof(CasterVertex);
  if (buffer_.size() < bytes) {
    buffer_ = gpu::Buffer();
    // Grown in powers of two: a pass's renders draw lists of many sizes.
    VkDeviceSize size = 4096;
    while (size < bytes) size *= 2;
    ASSIGN_OR_RETURN(buffer_, gpu::Buffer::Create(ctx, size, VK_BUFFER_USAGE_VERTEX_BUFFER_BIT));
  }
  buffer_.Upload(corners_.data(), corners_.size() * sizeof(CasterVertex));
  return absl::OkStatus();
}

namespace {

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

// The key of a light's map: the light, the plan and the keys of its casters; empty when a
// caster has none.
std::string MapKey(const Light& light, const ShadowPlan& plan, const CasterGeometry& casters) {
  Canon c;
  c.Str("cloudgi-shadow-map-v1");
  c.Light(light);
  c.Int(plan.faces), c.Int(plan.resolution);
  c.Float(plan.near_distance), c.Float(plan.far_distance);
  for (int f = 0; f < plan.faces; ++f) c.Mat(plan.view.view_proj[f]);
  c.Int(static_cast<int64_t>(plan.casters.size()));
  for (const uint32_t index : plan.casters) {
    const std::string key = casters.KeyOf(index);
    if (key.empty()) return "";
    c.Str(key);
  }
  return c.Finish();
}

}  // namespace

std::vector<ShadowPlan> PlanShadowMaps(const Scene& scene, const std::vector<ModelExtent>& models,
                                       std::vector<std::string>* over_budget) {
  std::vector<ShadowPlan> plans;
  for (const auto& [id, light] : scene.lights) {
    ShadowPlan plan = PlanShadow(light, models);
    if (plan.faces > 0) plans.push_back(std::move(plan));
  }
  *over_budget = FitShadowBudget(plans, kShadowTexelBudget);
  return plans;
}

void ShadowMapPass::Keep(Maps maps) const {
  kept_.clear();
  int64_t bytes = 0;
  for (Map& map : maps.maps) {
    const int64_t b = int64_t{map.distance.width()} * map.distance.height() * 4;
    if (map.key.empty() || map.distance.handle() == VK_NULL_HANDLE || bytes + b > keep_bytes_) {
      continue;
    }
    bytes += b;
    kept_[map.key] = std::move(map.distance);
  }
}

std::string ShadowMapPass::KeyOf(const Scene& scene, const ShadowPlan& plan,
                                 const CasterGeometry& casters) const {
  return keep_bytes_ > 0 ? MapKey(scene.lights.at(plan.light_id), plan, casters) : std::string();
}

absl::Status ShadowMapPass::RenderMap(const gpu::Context& ctx, const Scene& scene,
                                      const CasterGeometry& casters, const ShadowPlan& plan,
                                      const std::string& key, gpu::Image* distance,
                                      gpu::Image* depth, CasterBatch* batch) const {
  if (auto it = key.empty() ? kept_.end() : kept_.find(key); it != kept_.end()) {
    *distance = std::move(it->second);
    kept_.erase(it);
    ++kept_taken_;
    return absl::OkStatus();
  }
  const uint32_t res = static_cast<uint32_t>(plan.resolution);
  const uint32_t width = res * static_cast<uint32_t>(plan.faces);
  // Images of the same extent are used again as they are: a tiled bake renders thousands of
  // maps of a few sizes, and allocating each anew fragments the heap that holds them.
  if (distance->width() != width || distance->height() != res) {
    *distance = gpu::Image();
    ASSIGN_OR_RETURN(*distance, gpu::Image::Create(ctx, width, res, kDistanceFormat,
                                                   VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT |
                                                       VK_IMAGE_USAGE_STORAGE_BIT));
  }
  if (depth->width() != width || depth->height() != res) {
    *depth = gpu::Image();
    ASSIGN_OR_RETURN(*depth, gpu::Image::Create(ctx, width, res, kDepthFormat,
                                                VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT));
  }
  const Light& light = scene.lights.at(plan.light_id);
  std::vector<ShadowFace> faces;
  for (int f = 0; f < plan.faces; ++f) {
    // Each face has its own viewport: clipping to the face frustum keeps faces apart.
    faces.push_back({plan.view.view_proj[f], res * static_cast<uint32_t>(f), 0, res, res});
  }
  ShadowMetric metric;
  metric.origin = light.position;
  metric.far_distance = plan.far_distance;
  batch->Clear();
  ASSIGN_OR_RETURN(const size_t list, batch->Add(casters, plan.casters));
  RETURN_IF_ERROR(batch->Upload(ctx));
  RETURN_IF_ERROR(ctx.Submit(absl::StrCat("shadow map of light '", plan.light_id, "'"),
                             [&](VkCommandBuffer cmd) {
                               RecordFaces(cmd, faces, metric, *batch, list, *distance, *depth);
                             }));
  return absl::OkStatus();
}

absl::StatusOr<ShadowMapPass::Maps> ShadowMapPass::Render(
    const gpu::Context& ctx, const Scene& scene, const CasterGeometry& casters,
    const std::vector<ModelExtent>& models) const {
  Maps out;
  std::vector<ShadowPlan> plans = PlanShadowMaps(scene, models, &out.over_budget);
  const VkDeviceSize view_bytes = std::max<size_t>(1, plans.size()) * sizeof(GpuShadowView);
  ASSIGN_OR_RETURN(out.views,
                   gpu::Buffer::Create(ctx, view_bytes, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT));
  gpu::Image depth;
  CasterBatch batch;
  for (ShadowPlan& plan : plans) {
    out.views.Upload(&plan.view, sizeof(GpuShadowView), out.maps.size() * sizeof(GpuShadowView));
    out.by_light[plan.light_id] = out.maps.size();
    Map map{std::move(plan), gpu::Image(), ""};
    map.key = KeyOf(scene, map.plan, casters);
    RETURN_IF_ERROR(
        RenderMap(ctx, scene, casters, map.plan, map.key, &map.distance, &depth, &batch));
    out.maps.push_back(std::move(map));
  }
  return out;
}

void ShadowMapPass::RecordFaces(VkCommandBuffer cmd, const std::vector<ShadowFace>& faces,
                                const ShadowMetric& metric, const CasterBatch& batch, size_t list,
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
  VkRenderingInfo rendering{};
  rendering.sType = VK_STRUCTURE_TYPE_RENDERING_INFO;
  rendering.renderArea = {{0, 0}, {distance.width(), distance.height()}};
  rendering.layerCount = 1;
  rendering.colorAttachmentCount = 1;
  rendering.pColorAttachments = &colour_attachment;
  rendering.pDepthAttachment = &depth_attachment;
  vkCmdBeginRendering(cmd, &rendering);
  vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipeline_.handle());
  const VkBuffer vertices = batch.buffer_.handle();
  const VkDeviceSize offset = 0;
  vkCmdBindVertexBuffers(cmd, 0, 1, &vertices, &offset);
  for (const ShadowFace& face : faces) {
    const VkViewport viewport{static_cast<float>(face.x),
                              static_cast<float>(face.y),
                              static_cast<float>(face.width),
                              static_cast<float>(face.height),
                              0.0f,
                              1.0f};
    const VkRect2D scissor{{static_cast<int32_t>(face.x), static_cast<int32_t>(face.y)},
                           {face.width, face.height}};
    vkCmdSetViewport(cmd, 0, 1, &viewport);
    vkCmdSetScissor(cmd, 0, 1, &scissor);
    ShadowPush push{face.view_proj, glm::vec4(metric.origin, metric.far_distance),
                    glm::vec4(metric.sun_direction, metric.planar ? 1.0f : 0.0f), glm::vec4(0)};
    const auto [begin, end] = batch.lists_[list];
    for (size_t d = begin; d < end; ++d) {
      const CasterBatch::Draw& draw = batch.draws_[d];
      if (draw.count == 0) continue;
      push.material = draw.material;
      vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipeline_.layout(), 0, 1,
                              &draw.set, 0, nullptr);
      vkCmdPushConstants(cmd, pipeline_.layout(),
                         VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0, sizeof(push),
                         &push);
      vkCmdDraw(cmd, draw.count, 1, draw.first, 0);
    }
  }
  vkCmdEndRendering(cmd);
  gpu::ImageBarrier(cmd, distance, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL,
                    VK_IMAGE_LAYOUT_GENERAL, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                    VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT, VK_PIPELINE_STAGE_2_COMPUTE_SHADER_BIT,
                    VK_ACCESS_2_SHADER_STORAGE_READ_BIT);
}

}  // namespace cloudgi
