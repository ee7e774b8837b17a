// Shadow maps for point and spot lights (issue 3), rendered once per Bake from every caster and
// shared by all receiver models. Each texel stores the Euclidean distance (metres) from the
// light to the nearest caster along the texel centre's ray. A point light (or a spot wider than
// kMaxSpotHalfAngle) gets a cube: six 90-degree faces side by side in one (6 res) x res image,
// ordered +X -X +Y -Y +Z -Z; a spot light gets one perspective face covering its outer cone.
#ifndef CLOUDGI_SERVER_BAKE_SHADOW_MAPS_H_
#define CLOUDGI_SERVER_BAKE_SHADOW_MAPS_H_

#include <cstdint>
#include <glm/glm.hpp>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "common/mesh_blob.h"
#include "common/scene.h"
#include "server/bake/lights.h"
#include "server/gpu/context.h"
#include "server/gpu/pipeline.h"
#include "server/gpu/resources.h"

namespace cloudgi {

inline constexpr int kMinShadowResolution = 256;        // per face side, texels
inline constexpr int kMaxSpotShadowResolution = 2048;   // one face
inline constexpr int kMaxCubeShadowResolution = 1024;   // six faces: 6144 x 1024 texels
inline constexpr float kShadowOversample = 2.0f;        // shadow texels per lightmap texel
inline constexpr float kMaxSpotHalfAngle = 1.0471976f;  // 60 degrees; wider spots use a cube
// All of a bake's shadow maps live until its last model is lit: 64 Mi texels (256 MiB of R32F).
inline constexpr int64_t kShadowTexelBudget = int64_t{64} << 20;

// What the shadow planning needs to know about one model.
struct ModelExtent {
  const Model* model = nullptr;
  Bounds bounds;         // world, metres
  double density = 0.0;  // G-buffer samples per metre on its surface (texels x supersample)
};

// std430 mirror of ShadowView in shaders/direct_shadowed.comp.
struct GpuShadowView {
  glm::mat4 view_proj[6];      // world -> Vulkan clip space (z in [0, 1]) per face
  glm::mat4 inv_view_proj[6];  // the inverses
  glm::vec4 params;  // faces, resolution, source radius (m), texel angle at face centre (rad)
};
static_assert(sizeof(GpuShadowView) == 784);

// One light's shadow map, as planned on the CPU (unit-testable) and then rendered.
struct ShadowPlan {
  std::string light_id;
  int faces = 0;                              // 6 = cube, 1 = spot
  int resolution = 0;                         // texels per face side
  float near_distance = 0, far_distance = 0;  // metres from the light
  GpuShadowView view{};
  std::vector<std::string> casters;  // model ids, scene order
};

// The resolution rule: a receiver at distance `far` (metres, its farthest point from the light,
// capped by the range) with `density` (G-buffer samples per metre) gets kShadowOversample shadow
// texels per sample: res = 2 tan(half fov) * far * density * oversample, rounded up to a
// multiple of 64, clamped to [kMinShadowResolution, max_resolution]. PlanShadow takes the
// largest far * density over the receivers the light reaches; nearer parts of a receiver get
// finer shadow texels (the map is angular).
int ShadowResolution(double tan_half_fov, double far, double density, int max_resolution);

// Fits `plans` into `budget` texels as Render describes; returns the ids of the plans dropped
// (removed from `plans`). Halving a resolution updates the texel angle in its view.
std::vector<std::string> FitShadowBudget(std::vector<ShadowPlan>& plans, int64_t budget);

// The plan of `light`'s shadow map over `models`, or faces == 0 when it needs none (a
// directional light, casts_shadows off, no caster in range or no receiver it reaches).
ShadowPlan PlanShadow(const Light& light, const std::vector<ModelExtent>& models);

// Renders planned shadow maps with a graphics pipeline (depth test on linear distance).
class ShadowMapPass {
 public:
  static absl::StatusOr<ShadowMapPass> Create(const gpu::Context& ctx);

  struct Map {
    ShadowPlan plan;
    gpu::Image distance;  // R32_SFLOAT, (faces * res) x res, GENERAL after Render
  };
  struct Maps {
    std::vector<Map> maps;                   // planned lights with faces > 0, scene order
    std::map<std::string, size_t> by_light;  // light id -> index into maps
    gpu::Buffer views;                       // GpuShadowView per map, same order
    std::vector<std::string> over_budget;    // lights left unshadowed by kShadowTexelBudget
  };

  // Plans and renders every point/spot light of `scene` that casts shadows. Over
  // kShadowTexelBudget, every resolution is halved (not below kMinShadowResolution) until the
  // maps fit; lights that still do not fit (the last in scene order) stay unshadowed and are
  // listed in `over_budget`.
  absl::StatusOr<Maps> Render(const gpu::Context& ctx, const Scene& scene,
                              const std::map<std::string, MeshData>& meshes,
                              const std::vector<ModelExtent>& models) const;

 private:
  void Record(VkCommandBuffer cmd, const ShadowPlan& plan, const glm::vec3& light,
              VkBuffer vertices, const std::map<std::string, std::pair<uint32_t, uint32_t>>& ranges,
              const gpu::Image& distance, const gpu::Image& depth) const;

  gpu::ShaderModule vertex_;
  gpu::ShaderModule fragment_;
  gpu::GraphicsPipeline pipeline_;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_SHADOW_MAPS_H_
