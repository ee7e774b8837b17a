// Direct light (issues 2 and 3): point, spot and directional lights, Lambert, glTF range window
// and spot falloff, evaluated per G-buffer sample into a radiance image (E/pi). Point and spot
// lights with a shadow map are shadowed (soft, PCSS-style); a light with a visibility mask (a
// sun, see sun_shadow.h) is multiplied by it.
#ifndef CLOUDGI_SERVER_BAKE_DIRECT_LIGHT_PASS_H_
#define CLOUDGI_SERVER_BAKE_DIRECT_LIGHT_PASS_H_

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "server/bake/gbuffer_pass.h"
#include "server/bake/lights.h"
#include "server/bake/shadow_cache.h"
#include "server/gpu/context.h"
#include "server/gpu/pipeline.h"
#include "server/gpu/resources.h"

namespace cloudgi {

class DirectLightPass {
 public:
  // Lights per dispatch: each invocation loops over one batch, far below lavapipe's silent
  // 65,535-iteration cut per invocation.
  static constexpr uint32_t kLightsPerBatch = 1024;

  static absl::StatusOr<DirectLightPass> Create(const gpu::Context& ctx);

  // Writes radiance (rgb cd/m^2, w = coverage) for every sample of `gbuffer` into `radiance`
  // (RGBA32F, same size, any layout before; GENERAL after). `what` names the model in errors.
  // `light_ids[i]` names lights[i]; a light with a map in `shadows` (may be null) is shadowed
  // by it; one found in `masks` (light id -> R32F visibility per sample, gbuffer size,
  // GENERAL) by its mask. Unshadowed lights go first in batches, then one dispatch per
  // shadowed or masked light in light order, all accumulated in that fixed order
  // (deterministic, no atomics). The shadowed dispatches are submitted in groups whose maps
  // fit the cache's pool together.
  absl::Status Run(const gpu::Context& ctx, absl::string_view what, const GBuffer& gbuffer,
                   const std::vector<GpuLight>& lights, const std::vector<std::string>& light_ids,
                   ShadowMapCache* shadows, const std::map<std::string, const gpu::Image*>& masks,
                   const gpu::Image& radiance) const;
  // The same without masks (suns unshadowed).
  absl::Status Run(const gpu::Context& ctx, absl::string_view what, const GBuffer& gbuffer,
                   const std::vector<GpuLight>& lights, const std::vector<std::string>& light_ids,
                   ShadowMapCache* shadows, const gpu::Image& radiance) const {
    return Run(ctx, what, gbuffer, lights, light_ids, shadows, {}, radiance);
  }

 private:
  struct Shadowed {
    uint32_t light;                    // index into the uploaded light buffer
    size_t source;                     // index into light_ids
    const gpu::Image* mask = nullptr;  // the light's visibility mask (else its map)
    int slot = -1;                     // the map's slot in the cache, while pinned
  };
  // Upload order: unshadowed lights (batched) first, then the shadowed ones (one dispatch
  // each, `shadowed` filled with their indices). Returns the unshadowed count.
  static uint32_t Order(const std::vector<GpuLight>& lights,
                        const std::vector<std::string>& light_ids, ShadowMapCache* shadows,
                        const std::map<std::string, const gpu::Image*>& masks,
                        std::vector<GpuLight>* ordered, std::vector<Shadowed>* shadowed);
  void RecordShadowed(VkCommandBuffer cmd, const GBuffer& gbuffer,
                      const std::vector<Shadowed>& shadowed,
                      const std::vector<VkDescriptorSet>& sets) const;

  gpu::DescriptorSetLayout layout_;
  gpu::ShaderModule shader_;
  gpu::ComputePipeline pipeline_;
  gpu::DescriptorSetLayout shadowed_layout_;
  gpu::ShaderModule shadowed_shader_;
  gpu::ComputePipeline shadowed_pipeline_;
  gpu::DescriptorSetLayout masked_layout_;
  gpu::ShaderModule masked_shader_;
  gpu::ComputePipeline masked_pipeline_;
};

// Averages super-sample blocks (factor x factor) of covered samples into texels.
class DownsamplePass {
 public:
  static absl::StatusOr<DownsamplePass> Create(const gpu::Context& ctx);
  // Writes one chunk: the samples' size / factor texels at `origin` of `texels` (RGBA32F, in
  // GENERAL after). `samples` in GENERAL. The chunk at origin (0, 0) goes first: it takes
  // `texels` from any layout (contents discarded); later chunks keep what earlier ones wrote.
  absl::Status Run(const gpu::Context& ctx, absl::string_view what, const gpu::Image& samples,
                   int factor, glm::ivec2 origin, const gpu::Image& texels) const;

 private:
  gpu::DescriptorSetLayout layout_;
  gpu::ShaderModule shader_;
  gpu::ComputePipeline pipeline_;
};

// Workgroups (8x8 invocations each) covering width x height.
inline uint32_t Groups(uint32_t n) { return (n + 7) / 8; }

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_DIRECT_LIGHT_PASS_H_
