// The scene as the baker sees it: plain structs, no protobuf (design §2).
// Units: metres, linear RGB, glTF photometric units (candela for point/spot, lux for the sun).
#ifndef CLOUDGI_COMMON_SCENE_H_
#define CLOUDGI_COMMON_SCENE_H_

#include <cstdint>
#include <glm/glm.hpp>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "common/digest.h"

namespace cloudgi {

enum class AlphaMode { kOpaque = 0, kMask = 1, kBlend = 2 };

struct Material {
  std::string id;
  glm::vec4 base_color_factor{1.0f};  // linear RGBA
  Digest base_color_texture;          // encoded PNG/JPEG (sRGB); empty = none
  int base_color_texcoord = 0;        // 0 = TEXCOORD_0, 1 = TEXCOORD_1
  glm::vec3 emissive_factor{0.0f};    // linear RGB
  Digest emissive_texture;            // sRGB
  int emissive_texcoord = 0;
  float emissive_strength = 1.0f;  // KHR_materials_emissive_strength multiplier
  AlphaMode alpha_mode = AlphaMode::kOpaque;
  float alpha_cutoff = 0.5f;
  bool double_sided = false;
};

struct Model {
  std::string id;                         // stable editor id (glTF node path)
  std::string name;                       // for messages: the glTF mesh name
  Digest mesh;                            // mesh blob (common/mesh_blob.h)
  std::vector<std::string> material_ids;  // one per mesh primitive; "" = default material
  glm::mat4 world{1.0f};                  // object -> world, metres
  int lightmap_size = 0;                  // per-model override (node extras), 0 = settings
  float texel_density = 0.0f;             // per-model override, texels/m, 0 = settings
  bool casts_shadows = true;
  bool receives_gi = true;
};

enum class LightType { kPoint = 0, kSpot = 1, kDirectional = 2 };

struct Light {
  std::string id;
  LightType type = LightType::kPoint;
  glm::vec3 color{1.0f};   // linear RGB
  float intensity = 1.0f;  // point/spot: cd; directional: lux (illuminance at normal incidence)
  float range = 0.0f;      // metres; 0 = unbounded (glTF: undefined)
  float inner_cone_angle = 0.0f;           // radians
  float outer_cone_angle = 0.7853981634f;  // radians (glTF default pi/4)
  float source_size = 0.0f;  // radius (m) for point/spot; angular diameter (rad) for the sun
  bool casts_shadows = true;
  glm::vec3 position{0.0f};                // world space
  glm::vec3 direction{0.0f, 0.0f, -1.0f};  // world space, unit: the way the light travels
};

struct Environment {
  glm::vec3 sky_radiance{0.0f};  // linear RGB, cd/m^2
};

struct Scene {
  std::map<std::string, Model> models;
  std::map<std::string, Material> materials;
  std::map<std::string, Light> lights;
  Environment environment;
};

// Defaults live here so the client, the service and the baker agree on them.
struct BakeSettings {
  static constexpr float kDefaultTexelDensity = 16.0f;  // texels per metre
  static constexpr int kDefaultMinSize = 16;
  static constexpr int kDefaultMaxSize = 1024;
  static constexpr int kMaxSizeLimit = 8192;  // hard cap a request may ask for
  static constexpr int kDefaultSupersample = 4;
  // Indirect bounces the CLI bakes unless told (issue 4). The struct's own `bounces` stays 0
  // (direct light and sky only) for library callers, tests and benchmarks of direct light, and
  // on the wire a request says what it wants.
  static constexpr int kDefaultCliBounces = 3;  // the seed's 4x4 (issue 3)
  // A model's super-sampled raster is baked in chunks of at most this many samples per side
  // (4 RGBA32F G-buffer images + radiance = 80 MiB per chunk), so memory and every GPU binding
  // stay bounded whatever the lightmap size.
  static constexpr int kChunkSamples = 1024;
  // Indirect light (surfels) is computed on a coarser raster: this fraction of the lightmap side.
  static constexpr float kDefaultIndirectResolutionScale = 0.25f;
  // CPU memory for the sun shadow map cache (all suns of a bake together, design §4.3): a map
  // that would need more gets coarser shadow texels (with a warning).
  static constexpr int64_t kDefaultSunShadowCacheBytes = int64_t{1} << 30;  // 1 GiB

  float texel_density = kDefaultTexelDensity;
  int resolution = 0;  // > 0: every model gets resolution x resolution
  int min_size = kDefaultMinSize;
  int max_size = kDefaultMaxSize;
  int supersample = kDefaultSupersample;  // samples per texel per axis
  int bounces = 0;
  float indirect_resolution_scale = kDefaultIndirectResolutionScale;  // in (0, 1]
  // No incremental reuse (docs/minpatch.md): every lightmap is baked for this revision.
  bool exact = false;
  // Incremental bakes: the largest bound on a reused model's relative irradiance change.
  static constexpr float kDefaultReuseThreshold = 0.005f;
  float reuse_threshold = kDefaultReuseThreshold;
  int64_t sun_shadow_cache_bytes = kDefaultSunShadowCacheBytes;  // >= 1 MiB
  // Tiled indirect light (issue 5, server/bake/tiles.h, memory_plan.h): a world grid over x
  // and z of this side (m). Each tile gathers fine surfels of the models within `tile_margin`
  // (m) of it and sees the rest through a coarse whole-scene cloud. tile_size 0 = automatic:
  // untiled when the bake fits `memory_budget_bytes`, else the largest tile that does;
  // tile_margin 0 = automatic (DefaultTileMargin).
  float tile_size = 0.0f;
  float tile_margin = 0.0f;
  // Peak resident memory the bake plans for; 0 = DefaultMemoryBudget() (from the machine). A
  // bake that cannot fit is refused before it starts (RESOURCE_EXHAUSTED).
  int64_t memory_budget_bytes = 0;
  // Bake-internal (not on the wire): the grid's anchor (x, z, m); tests move it.
  glm::vec2 tile_origin{0.0f};
  // Bake-internal: side / distance of the far-field clusters a tile sees beyond its margin
  // (server/bake/far_field.h, kFarClusterRatio); tests raise it so clusters form in a small level.
  float far_cluster_ratio = 0.1f;
  // Bake-internal: stitch lightmap seams (server/bake/seams.h). Not on the wire; tests turn it
  // off to measure the unstitched seams.
  bool stitch_seams = true;
  // Bake-internal: chunk side in samples (0 = kChunkSamples). Tests make it small.
  int chunk_samples = 0;
  // Bake-internal: bytes of the point/spot shadow map pool of a tiled or incremental bake
  // (0 = kShadowPoolBytes, server/bake/shadow_cache.h; never below the largest map). The
  // lightmaps do not depend on it, so no digest holds it; tests make it small.
  int64_t shadow_pool_bytes = 0;
  // Bake-internal: bytes the input's mesh source keeps (0 = the plan's, BakePlan::
  // mesh_cache_bytes, server/bake/memory_plan.h). The lightmaps do not depend on it; tests make
  // it small.
  int64_t mesh_cache_bytes = 0;
  // Bake-internal: device memory of at least this many bytes gets pages of its own on a CPU
  // device (gpu::Context::MapsMemory; 0 = the bake's choice: 1 MiB tiled, never untiled; < 0 =
  // never). The lightmaps do not depend on it; tests compare both ways.
  int64_t mapped_memory_min_bytes = 0;
  // Bake-internal: a tiled bake keeps sun maps of at most this many bytes in memory and larger
  // ones in its temporary file (0 = kSunResidentBytes, server/bake/memory_plan.h; < 0 = none: a
  // tiled bake keeps every sun map on disk). The lightmaps do not depend on it; bench_tiles sets
  // -1 so that its worlds of every size compare like for like.
  int64_t sun_resident_bytes = 0;
};

}  // namespace cloudgi

#endif  // CLOUDGI_COMMON_SCENE_H_
