#include "server/bake/bake_model.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "server/bake/chunks.h"
#include "server/bake/lights.h"
#include "server/gpu/commands.h"

namespace cloudgi {

absl::StatusOr<Passes> CreatePasses(const gpu::Context& ctx) {
  ASSIGN_OR_RETURN(GBufferPass gbuffer, GBufferPass::Create(ctx));
  ASSIGN_OR_RETURN(DirectLightPass direct, DirectLightPass::Create(ctx));
  ASSIGN_OR_RETURN(DownsamplePass downsample, DownsamplePass::Create(ctx));
  ASSIGN_OR_RETURN(GutterPass gutter, GutterPass::Create(ctx));
  ASSIGN_OR_RETURN(ShadowMapPass shadow, ShadowMapPass::Create(ctx));
  ASSIGN_OR_RETURN(SunShadowPass sun, SunShadowPass::Create(ctx));
  ASSIGN_OR_RETURN(TextureCache textures, TextureCache::Create(ctx));
  return Passes{std::move(gbuffer), std::move(direct), std::move(downsample), std::move(gutter),
                std::move(shadow),  std::move(sun),    std::move(textures)};
}

float ShadowSamplesPerTexel(const BakeSettings& settings) {
  return static_cast<float>(std::min(settings.supersample, 2));
}

namespace {

// RGBA32F texels -> half-float Lightmap; counts texels with a channel beyond the half range.
Lightmap ToLightmap(const std::string& model_id, int size, const std::vector<float>& rgba,
                    int64_t* clamped) {
  Lightmap lm{model_id, size, size, std::vector<uint16_t>(static_cast<size_t>(size) * size * 3)};
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const float* p = &rgba[(static_cast<size_t>(y) * size + x) * 4];
      const glm::vec3 v(p[0], p[1], p[2]);
      if (!(std::isfinite(v.r) && std::isfinite(v.g) && std::isfinite(v.b)) ||
          glm::any(glm::greaterThan(v, glm::vec3(kMaxHalf)))) {
        ++*clamped;
      }
      lm.Set(x, y, v);
    }
  }
  return lm;
}

// G-buffer -> [sun masks] -> direct -> [indirect] -> down-sample of one chunk of a model, into
// its place in `texels` (the model's RGBA32F texel image).
absl::Status BakeChunk(const gpu::Context& ctx, Passes& passes, const BakeInput& input,
                       ShadowMapCache& shadows, const std::vector<SunShadowMap>& suns,
                       const Model& model, int32_t model_index,
                       const std::vector<const Material*>& materials, const SampleChunk& chunk,
                       int samples, const IndirectLight* indirect, const gpu::Image& texels) {
  ASSIGN_OR_RETURN(const std::shared_ptr<const MeshData> held, MeshOf(input, model));
  const MeshData& mesh = *held;
  const std::string what = absl::StrCat("model '", model.id, "'");
  const int factor = input.settings.supersample;
  const uint32_t w = static_cast<uint32_t>(chunk.size.x), h = static_cast<uint32_t>(chunk.size.y);
  ASSIGN_OR_RETURN(GBuffer gbuffer, GBuffer::Create(ctx, w, h));
  gbuffer.origin = chunk.origin;
  gbuffer.extent = glm::ivec2(samples);
  gbuffer.supersample = factor;
  RETURN_IF_ERROR(
      passes.gbuffer.Run(ctx, model, mesh, materials, input.textures, passes.textures, gbuffer));
  const VkImageUsageFlags usage = VK_IMAGE_USAGE_STORAGE_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT;
  ASSIGN_OR_RETURN(gpu::Image radiance, gpu::Image::Create(ctx, w, h, GBuffer::kFormat, usage));
  // Only the lights and the part of each sun map that reach this chunk's part of the model.
  // A chunk no triangle meets still runs (with no lights) to write its texels as uncovered.
  const std::optional<Bounds> bounds = ChunkWorldBounds(mesh, model.world, chunk, samples);
  std::vector<std::string> light_ids;
  const std::vector<GpuLight> lights =
      bounds ? LightsFor(input.scene, *bounds, &light_ids) : std::vector<GpuLight>();
  std::vector<gpu::Image> mask_images;  // one per sun
  mask_images.reserve(suns.size());
  std::map<std::string, const gpu::Image*> masks;
  for (const SunShadowMap& sun : suns) {
    if (!bounds) break;
    ASSIGN_OR_RETURN(gpu::Image mask, passes.sun.Mask(ctx, what, sun, *bounds, gbuffer));
    mask_images.push_back(std::move(mask));
    masks[sun.plan.light_id] = &mask_images.back();
  }
  RETURN_IF_ERROR(
      passes.direct.Run(ctx, what, gbuffer, lights, light_ids, &shadows, masks, radiance));
  if (indirect != nullptr) {
    RETURN_IF_ERROR(indirect->AddTo(ctx, what, model_index, gbuffer, radiance));
  }
  return passes.downsample.Run(ctx, what, radiance, factor, chunk.origin / factor, texels);
}

}  // namespace

absl::StatusOr<Lightmap> BakeModel(const gpu::Context& ctx, Passes& passes, const BakeInput& input,
                                   ShadowMapCache& shadows, const std::vector<SunShadowMap>& suns,
                                   const Model& model, int32_t model_index, int size,
                                   const Reporter& report, std::vector<BakeWarning>* warnings,
                                   const IndirectLight* indirect) {
  const std::string what = absl::StrCat("model '", model.id, "'");
  std::vector<const Material*> materials;
  for (const std::string& id : model.material_ids) {
    materials.push_back(id.empty() ? nullptr : &input.scene.materials.at(id));
  }
  const int factor = input.settings.supersample;
  const int samples = size * factor;
  const uint32_t texels = static_cast<uint32_t>(size);
  const VkImageUsageFlags usage = VK_IMAGE_USAGE_STORAGE_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT;
  const VkFormat format = GBuffer::kFormat;

  const uint32_t max_viewport = std::min(ctx.properties().limits.maxViewportDimensions[0],
                                         ctx.properties().limits.maxViewportDimensions[1]);
  if (static_cast<uint32_t>(samples) > max_viewport) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": lightmap size x supersample = ", samples,
                     " samples per side exceeds this device's viewport limit of ", max_viewport,
                     " (lower --supersample or the lightmap size)"));
  }
  ASSIGN_OR_RETURN(gpu::Image lit, gpu::Image::Create(ctx, texels, texels, format, usage));
  const int limit =
      input.settings.chunk_samples > 0 ? input.settings.chunk_samples : BakeSettings::kChunkSamples;
  const std::vector<SampleChunk> chunks = SampleChunks(samples, factor, limit);
  for (size_t c = 0; c < chunks.size(); ++c) {
    report("direct", 0.8 * static_cast<double>(c) / static_cast<double>(chunks.size()));
    RETURN_IF_ERROR(BakeChunk(ctx, passes, input, shadows, suns, model, model_index, materials,
                              chunks[c], samples, indirect, lit));
  }
  report("gutter", 0.8);
  ASSIGN_OR_RETURN(gpu::Image result, gpu::Image::Create(ctx, texels, texels, format, usage));
  RETURN_IF_ERROR(passes.gutter.Run(ctx, what, lit, result));
  report("readback", 0.9);
  std::vector<float> rgba(static_cast<size_t>(texels) * texels * 4);
  RETURN_IF_ERROR(gpu::DownloadImage(ctx, result, VK_IMAGE_LAYOUT_GENERAL,
                                     VK_PIPELINE_STAGE_2_COMPUTE_SHADER_BIT, rgba.data(),
                                     rgba.size() * sizeof(float)));
  int64_t clamped = 0;
  Lightmap lm = ToLightmap(model.id, size, rgba, &clamped);
  if (clamped > 0) {
    warnings->push_back({model.id, absl::StrCat(clamped, " texels exceeded the half-float range (",
                                                kMaxHalf, " cd/m^2) and were clamped")});
  }
  return lm;
}

absl::StatusOr<std::vector<SunShadowMap>> RenderSuns(
    const gpu::Context& ctx, const Passes& passes, const BakeInput& input,
    const CasterGeometry& casters, const std::vector<ModelExtent>& extents, int64_t cache_bytes,
    bool on_disk, const std::vector<Bounds>* only, std::vector<BakeWarning>* warnings) {
  std::vector<SunShadowPlan> plans;
  int64_t suns = 0;
  for (const auto& [id, light] : input.scene.lights) {
    suns += light.type == LightType::kDirectional && light.casts_shadows;
  }
  if (suns == 0) return std::vector<SunShadowMap>();
  const int64_t budget = cache_bytes / suns;
  for (const auto& [id, light] : input.scene.lights) {
    SunShadowPlan plan = PlanSunShadow(light, extents, budget);
    if (plan.width <= 0) continue;

    if (plan.Reduced()) {
      warnings->push_back(
          {id, absl::StrCat(
                   "sun shadow map reduced to ", plan.width, "x", plan.height, " texels of ",
                   plan.texel, " m (the texel density asks for ", plan.wanted_texel,
                   " m) to fit a sun cache of ", cache_bytes >> 20, " MiB (sun_shadow_cache_mb ",
                   input.settings.sun_shadow_cache_bytes >> 20, ", within the memory budget)")});
    }
    plans.push_back(std::move(plan));
  }
  std::vector<SunShadowMap> maps;

  if (plans.empty()) return maps;
  for (const SunShadowPlan& plan : plans) {
    ASSIGN_OR_RETURN(SunShadowMap map,
                     passes.sun.Render(ctx, passes.shadow, casters, plan, on_disk, only));
    maps.push_back(std::move(map));
  }
  return maps;
}

}  // namespace cloudgi

namespace cloudgi {

BakeInput WarmUpInput() {
  BakeInput in;
  // A 4 m ground quad (y = 0, normal +y) and a 2 m wall standing on it (x = 0, normal +x);
  // TEXCOORD_1 spans [0,1]^2 on each.
  const auto add = [&in](const std::string& id, const std::vector<glm::vec3>& corners,
                         const glm::vec3& normal) {
    MeshData mesh;
    mesh.positions = corners;
    mesh.normals.assign(4, normal);
    mesh.uv1 = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    mesh.indices = {0, 2, 1, 0, 3, 2};
    mesh.primitives = {{0, 6}};
    const Digest digest = DigestOf(EncodeMesh(mesh));
    in.meshes[digest.hash] = std::move(mesh);
    Model& m = in.scene.models[id];
    m.id = id;
    m.name = id;
    m.mesh = digest;
    m.material_ids = {""};
  };
  add("warm-up/ground", {{-2, 0, -2}, {2, 0, -2}, {2, 0, 2}, {-2, 0, 2}}, {0, 1, 0});
  add("warm-up/wall", {{0, 0, -1}, {0, 0, 1}, {0, 2, 1}, {0, 2, -1}}, {1, 0, 0});
  Light& lamp = in.scene.lights["warm-up/lamp"];
  lamp.id = "warm-up/lamp";
  lamp.type = LightType::kPoint;
  lamp.intensity = 10;
  lamp.range = 10;
  lamp.position = {1, 1.5f, 0};
  Light& sun = in.scene.lights["warm-up/sun"];
  sun.id = "warm-up/sun";
  sun.type = LightType::kDirectional;
  sun.intensity = 1000;
  sun.direction = glm::normalize(glm::vec3(-1, -2, -0.5f));
  sun.source_size = 0.0093f;
  in.scene.environment.sky_radiance = glm::vec3(100);
  in.settings.resolution = 16;
  in.settings.bounces = 1;
  return in;
}

}  // namespace cloudgi

namespace cloudgi {

WarmDevice::WarmDevice(std::unique_ptr<State> state) : state_(std::move(state)) {}
WarmDevice::WarmDevice(WarmDevice&& other) noexcept = default;
WarmDevice& WarmDevice::operator=(WarmDevice&& other) noexcept = default;
WarmDevice::~WarmDevice() = default;

absl::StatusOr<WarmDevice> WarmDevice::Open() {
  ASSIGN_OR_RETURN(gpu::Context ctx, gpu::Context::Create());
  ASSIGN_OR_RETURN(Passes passes, CreatePasses(ctx));
  // Bakes that follow each other share most shadow maps and sun blocks.
  passes.shadow.KeepMaps(kKeptShadowMapBytes);
  passes.sun.KeepBlocks(kKeptSunBytes);
  WarmDevice device(std::make_unique<State>(State{std::move(ctx), std::move(passes)}));
  RETURN_IF_ERROR(Bake(WarmUpInput(), nullptr, &device).status());
  return device;
}

}  // namespace cloudgi
