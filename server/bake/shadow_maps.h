// Shadow maps for point and spot lights (issue 3), rendered from every caster in range and
// shared by all receiver models (a bake reads them through ShadowMapCache, shadow_cache.h). Each
// texel stores the Euclidean distance (metres) from the light to the nearest caster along the texel
// centre's ray. A point light (or a spot wider than kMaxSpotHalfAngle) gets a cube: six 90-degree
// faces side by side in one (6 res) x res image, ordered +X -X +Y -Y +Z -Z; a spot light gets one
// perspective face covering its outer cone.
#ifndef CLOUDGI_SERVER_BAKE_SHADOW_MAPS_H_
#define CLOUDGI_SERVER_BAKE_SHADOW_MAPS_H_

#include <array>
#include <cstdint>
#include <glm/glm.hpp>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "common/image_io.h"
#include "common/mesh_blob.h"
#include "common/scene.h"
#include "server/bake/bake.h"
#include "server/bake/gbuffer_pass.h"
#include "server/bake/lights.h"
#include "server/gpu/context.h"
#include "server/gpu/pipeline.h"
#include "server/gpu/resources.h"
#include "server/store/derived_cache.h"

namespace cloudgi {

inline constexpr int kMinShadowResolution = 256;        // per face side, texels
inline constexpr int kMaxSpotShadowResolution = 2048;   // one face
inline constexpr int kMaxCubeShadowResolution = 1024;   // six faces: 6144 x 1024 texels
inline constexpr float kShadowOversample = 2.0f;        // shadow texels per lightmap texel
inline constexpr float kMaxSpotHalfAngle = 1.0471976f;  // 60 degrees; wider spots use a cube
// An untiled bake's shadow maps live until its last model is lit: 64 Mi texels (256 MiB of
// R32F). A tiled bake holds at most kShadowPoolBytes of maps instead.
inline constexpr int64_t kShadowTexelBudget = int64_t{64} << 20;

// What the shadow planning needs to know about one model.
struct ModelExtent {
  const Model* model = nullptr;
  Bounds bounds;         // world, metres
  double density = 0.0;  // shadow samples per metre on its surface (texels x min(supersample, 2))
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
  // The casters within range: indices into the ModelExtents it was planned from (scene order),
  // which the CasterGeometry drawing it was built from too. Indices, not ids: an untiled bake
  // holds a plan per light, and an id was a string per caster per plan.
  std::vector<uint32_t> casters;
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

// Every point/spot light's plan fitted into kShadowTexelBudget together (an untiled bake's
// maps, and what Render renders); the lights left unshadowed go to `over_budget`.
std::vector<ShadowPlan> PlanShadowMaps(const Scene& scene, const std::vector<ModelExtent>& models,
                                       std::vector<std::string>* over_budget);

// One draw of caster triangles: the opaque primitives of a model together, or one alpha-tested
// (MASK) or translucent (BLEND) primitive with its base colour texture.
struct CasterDraw {
  int32_t primitive = -1;  // into the mesh's primitives; -1: every opaque one, in order
  int texcoord = 0;        // the base colour texture's set (0 or 1)
  // x = base colour alpha factor, y = alpha mode (0 opaque, 1 MASK, 2 BLEND), z = alpha
  // cutoff, w = 1 when the texture's alpha is multiplied in (shaders/shadow.frag).
  glm::vec4 material{1.0f, 0.0f, 0.5f, 0.0f};
  VkDescriptorSet set = VK_NULL_HANDLE;  // the base colour texture (white where none)
};

struct CasterModel {
  const Model* model = nullptr;  // null: casts no shadow
  std::vector<CasterDraw> draws;
  // CasterKey (canon.h), what its shadow depends on, as its 32 bytes: held for every caster
  // through the bake, where its hex string took an 80 B block of heap besides (0.16 MiB at
  // 1 km², heaptrack).
  std::array<uint8_t, 32> key{};
};

// The shadow casters of a bake (models with casts_shadows): their draws and keys, and where their
// meshes are. Their triangles become vertices only for the render that draws them (CasterBatch):
// a whole-scene vertex buffer held for the bake grew with the world, ~20 B per triangle corner
// (docs/tiles.md), while a render draws only the casters within a light's range or a sun block.
struct CasterGeometry {
  const BakeInput* input = nullptr;  // the scene and its meshes (MeshOf); not owned
  gpu::DescriptorPool pool;          // owns the draws' sets
  // By index into the ModelExtents it was built from (scene order). A vector, not a map by
  // id: it is held through the bake, and with the map's nodes and id copies BuildCasters' blocks
  // were 0.42 MiB of the 1 km² city's heap, 0.23 without (2,315 casters; heaptrack).
  std::vector<CasterModel> models;
  // Where sun map blocks drawn from these casters are kept across bakes (sun_shadow.h,
  // server/store/derived_cache.h). Null: none. Not owned.
  const DerivedCache* derived = nullptr;

  // The CasterKey of model `index` (into the extents), in hex; empty when it casts no shadow.
  std::string KeyOf(uint32_t index) const;
};

// Mirrors the vertex inputs of shaders/shadow.vert.
struct CasterVertex {
  glm::vec3 world;  // metres
  glm::vec2 uv;     // the base colour texture's texcoord set
};

// The world-space triangle corners of lists of casters, for one submission: Clear, Add each
// list, Upload, then record each list (ShadowMapPass::RecordFaces). Its buffers keep their size
// for the next submission, so a pass that renders thousands of maps allocates a few times.
class CasterBatch {
 public:
  void Clear();
  // Appends the draws of the models `casters` (indices into geometry.models) in the order
  // given (models that cast no shadow are skipped); returns the list's index. Errors are the
  // mesh source's (MeshOf).
  absl::StatusOr<size_t> Add(const CasterGeometry& geometry, const std::vector<uint32_t>& casters);
  absl::Status Upload(const gpu::Context& ctx);

 private:
  friend class ShadowMapPass;
  struct Draw {
    uint32_t first = 0, count = 0;  // vertices in buffer_
    glm::vec4 material{0.0f};
    VkDescriptorSet set = VK_NULL_HANDLE;
  };
  std::vector<CasterVertex> corners_;
  std::vector<Draw> draws_;
  std::vector<std::pair<size_t, size_t>> lists_;  // draws_[first, second)
  gpu::Buffer buffer_;                            // corners_, uploaded; VERTEX_BUFFER
};

// One viewport of a shadow render: its rectangle in the target and its world -> clip matrix.
struct ShadowFace {
  glm::mat4 view_proj;
  uint32_t x = 0, y = 0, width = 0, height = 0;
};

// What a shadow texel stores: the distance (m) from `origin` to the nearest caster, Euclidean
// (point/spot) or along `sun_direction` (a sun's orthographic map: depth below a plane through
// origin). The depth test orders by the same distance / far_distance.
struct ShadowMetric {
  glm::vec3 origin{0.0f};
  float far_distance = 1.0f;
  bool planar = false;
  glm::vec3 sun_direction{0.0f, -1.0f, 0.0f};  // unit; used when planar
};

// Renders planned shadow maps with a graphics pipeline (depth test on linear distance).
class ShadowMapPass {
 public:
  static absl::StatusOr<ShadowMapPass> Create(const gpu::Context& ctx);

  // The casters of `models` (those with casts_shadows) in `input` (which must outlive the
  // result), base colour textures uploaded through `cache`. Built once per bake for every
  // shadow map.
  absl::StatusOr<CasterGeometry> BuildCasters(const gpu::Context& ctx, const BakeInput& input,
                                              TextureCache& cache,
                                              const std::vector<ModelExtent>& models) const;

  // Records one render of `casters` into `distance` (R32_SFLOAT colour; GENERAL after, ready
  // for compute reads or a transfer) with `depth` (D32) as the depth buffer, one draw set per
  // face. Both images are cleared first: distance to 1e30 ("nothing").
  void RecordFaces(VkCommandBuffer cmd, const std::vector<ShadowFace>& faces,
                   const ShadowMetric& metric, const CasterBatch& batch, size_t list,
                   const gpu::Image& distance, const gpu::Image& depth) const;

  struct Map {
    ShadowPlan plan;
    gpu::Image distance;  // R32_SFLOAT, (faces * res) x res, GENERAL after Render
    // The digest of what its texels depend on: the light, the plan and its casters' keys
    // (CasterModel::key); empty without keys or without KeepMaps.
    std::string key;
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
  // A map kept from an earlier bake (Keep) under the same key is taken instead of rendered.
  // A bake reads its maps through a ShadowMapCache (shadow_cache.h), which renders them with
  // RenderMap as they are needed.
  absl::StatusOr<Maps> Render(const gpu::Context& ctx, const Scene& scene,
                              const CasterGeometry& casters,
                              const std::vector<ModelExtent>& models) const;

  // Renders `plan`'s map into `*distance` (made anew unless it already has the plan's extent)
  // with `*depth` as its depth buffer (the same) and `*batch` for its casters' corners, or moves
  // in the map kept from an earlier bake under `key` (when non-empty; KeyOf).
  absl::Status RenderMap(const gpu::Context& ctx, const Scene& scene, const CasterGeometry& casters,
                         const ShadowPlan& plan, const std::string& key, gpu::Image* distance,
                         gpu::Image* depth, CasterBatch* batch) const;
  // What a map's texels depend on (the light, the plan, its casters' keys); empty unless this
  // pass keeps maps (KeepMaps): hashing every caster key of every map is not free.
  std::string KeyOf(const Scene& scene, const ShadowPlan& plan,
                    const CasterGeometry& casters) const;

  // After KeepMaps, Render keys its maps, and Keep holds the keyed maps of `maps`, in order, up
  // to `max_bytes`, for the next bake on this pass (a warm device's bakes follow each other: an
  // edit's next bake renders again only the maps whose light or casters changed). Keep replaces
  // what was kept.
  void KeepMaps(int64_t max_bytes) { keep_bytes_ = max_bytes; }
  void Keep(Maps maps) const;
  int64_t kept_taken() const { return kept_taken_; }  // maps Render took from Keep, in all

 private:
  gpu::DescriptorSetLayout layout_;  // binding 0: base colour texture (fragment)
  gpu::ShaderModule vertex_;
  gpu::ShaderModule fragment_;
  gpu::GraphicsPipeline pipeline_;
  // Maps of an earlier bake, by key (Keep). A cache: Render and Keep stay logically const.
  int64_t keep_bytes_ = 0;
  mutable std::map<std::string, gpu::Image> kept_;
  mutable int64_t kept_taken_ = 0;
};

// What a warm device keeps of one bake's point and spot maps for the next (R32F texels).
inline constexpr int64_t kKeptShadowMapBytes = int64_t{128} << 20;

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_SHADOW_MAPS_H_
