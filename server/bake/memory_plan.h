// The bake's plan before any GPU work (issue 5, design §4 step 1): how the world is tiled and
// what that costs in resident memory, checked against the memory budget. A bake that cannot
// fit is refused with RESOURCE_EXHAUSTED naming the setting to change; it never runs out of
// memory halfway.
//
// The estimate is a model, not an accounting of every allocation: per-surfel and per-texel
// costs measured on lavapipe (which keeps "GPU" memory in the process) plus the exact sizes of
// the largest buffers (shadow maps, the sun cache, G-buffer chunks). bench/tiles reports it
// next to the measured peak RSS.
#ifndef CLOUDGI_SERVER_BAKE_MEMORY_PLAN_H_
#define CLOUDGI_SERVER_BAKE_MEMORY_PLAN_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "server/bake/bake.h"
#include "server/bake/shadow_maps.h"
#include "server/bake/tiles.h"

namespace cloudgi {

// Peak resident bytes of a bake, by what holds them.
struct MemoryEstimate {
  // Held for the whole bake (a warm device keeps its shadow maps and sun blocks through the
  // seams too).
  int64_t runtime = 0;      // the process, the Vulkan driver, pipelines
  int64_t scene = 0;        // the input's meshes and textures, or its mesh source's cache
  int64_t shadow_maps = 0;  // point and spot maps (R32F), planned as Render plans them
  int64_t sun_cache = 0;    // the sun shadow caches (R32F), as planned under the cache budget
  // Held through the tiles only.
  int64_t coarse_cloud = 0;  // the coarse whole-scene cloud and its per-bounce radiosity
  // Held through the tiles unless they wait in a tiled bake's spill file (`*_spilled`,
  // lightmap_spill.h), and at the end: every finished lightmap (RGB half; the seams and an
  // output without BakeInput::lightmap_sink), and the bake record this bake writes (every
  // model's final surfels) with, incremental, the earlier bake's it starts from
  // (server/bake/bake_record.h), which leave one entry at a time to BakeInput::record_sink.
  int64_t lightmaps = 0;
  int64_t records = 0;
  bool lightmaps_spilled = false;  // tiled
  bool records_spilled = false;    // tiled and not incremental (its later rounds read them)
  bool records_streamed = false;   // spilled, and read back into a record sink at the end
  // Held one at a time, during the tiles.
  int64_t coarse_solve = 0;  // while the coarse cloud bounces
  int64_t tile_solve = 0;    // the largest tile's fine surfels, octree and gathers
  int64_t raster = 0;        // the largest raster in flight: a G-buffer chunk or surfel raster

  int64_t Held() const { return runtime + scene + shadow_maps + sun_cache; }
  int64_t Tiles() const {
    return Held() + coarse_cloud + (lightmaps_spilled ? 0 : lightmaps) +
           (records_spilled ? 0 : records) + std::max(coarse_solve, tile_solve) + raster;
  }
  int64_t End() const { return Held() + lightmaps + (records_streamed ? 0 : records); }
  int64_t Peak() const { return std::max(Tiles(), End()); }
  // "1234 MiB: runtime 160 + scene 12 + … MiB", and with a spill what the end holds.
  std::string Describe() const;
};

// A tiled bake keeps a sun map larger than this in its temporary file whatever the budget: its
// memory is set by its tile, not by the world (design §4 step 1).
inline constexpr int64_t kSunResidentBytes = int64_t{64} << 20;

inline constexpr int64_t kMinMeshCacheBytes = int64_t{1} << 20;

struct BakePlan {
  bool tiled = false;
  float tile_size = 0, tile_margin = 0;  // metres, resolved (tiled only)
  // The safety margin (m) the plan's tiles have or would have: an incremental bake re-bakes the
  // models within it of an edit, tiled or not (server/bake/incremental.h).
  float margin = 0;
  std::vector<Tile> tiles;      // untiled: one tile owning every model
  int64_t memory_budget = 0;    // bytes, resolved
  int64_t sun_cache_bytes = 0;  // the suns' cache budget (map size cap)
  bool sun_on_disk = false;     // the maps live in temporary files, not in memory
  // What the input's mesh source keeps (MeshSource::SetCacheBytes): tiled, twice the meshes
  // within the largest tile's margin (its lamps' casters reach past it), at least
  // kMinMeshCacheBytes; untiled, all of them. 0 without a source.
  int64_t mesh_cache_bytes = 0;
  MemoryEstimate memory;
};

// The memory budget of a bake whose settings give none, in this process: DefaultMemoryBudget
// (common/machine.h) under this process's RLIMIT_AS. The server fills it in before a bake's
// action key is made (the plan depends on it).
int64_t DefaultBakeMemoryBudget();

// Default safety margin (m) around tiles of a bake at `texel_density` (texels/m; the models'
// median) with these settings: four coarse-cloud surfel spacings, and at least 8 m. Beyond the
// margin a tile sees the coarse cloud only, so the margin must hold several of its surfels
// before the coarse geometry stands in for the fine.
float DefaultTileMargin(double texel_density, const BakeSettings& settings);

// What the plan and the bake read of each model's mesh, in scene order: read once for all of it
// (a mesh source loads a mesh again for every reading, mesh_source.h).
struct MeshFacts {
  double uv_area = 0;  // the lightmap UVs' utilisation: UvArea, at most 1
  double density = 0;  // lightmap texels per metre (LightmapDensity)
  int64_t bytes = 0;   // MeshBytes
};
struct SceneFacts {
  std::vector<const Model*> models;
  std::vector<int> sizes;            // lightmap sides (LightmapSizeFor)
  std::vector<Bounds> bounds;        // world, metres
  std::vector<ModelExtent> extents;  // for the shadow plans
  std::vector<MeshFacts> meshes;
};
// Of a validated input; errors are its mesh source's.
absl::StatusOr<SceneFacts> ReadSceneFacts(const BakeInput& input);

// Plans `input` (validated) from its facts (ReadSceneFacts).
//   tile_size > 0: that grid (when the bake has indirect light); the bake must fit the budget.
//   tile_size = 0: untiled when it fits, else the largest tile of 1024, 512, …, 8 m that fits.
// The sun maps stay in memory when that fits; else they go to temporary files (a coarser map
// in memory would need more: its blocks render in the same batch, and its texels stay).
// RESOURCE_EXHAUSTED when nothing fits, naming --memory-budget (and --tile-size when it was
// given), with the estimate's breakdown.
absl::StatusOr<BakePlan> PlanBake(const BakeInput& input, const SceneFacts& facts);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_MEMORY_PLAN_H_
