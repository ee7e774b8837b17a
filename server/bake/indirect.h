// Indirect light in the bake (issue 4; design §4 steps 4-7): surfels at a coarser indirect
// resolution, bounces through the octree gather, K-nearest interpolation to lightmap samples.
//
// Units (design "Units, once"): surfel emission and radiosity B are exitance (lm/m²); the
// G-buffer's emission and the direct pass's output are radiance (cd/m²) and E/π, so both are
// multiplied by π here. Irradiance E is lux. What goes into the lightmap is E_indirect / π.
#ifndef CLOUDGI_SERVER_BAKE_INDIRECT_H_
#define CLOUDGI_SERVER_BAKE_INDIRECT_H_

#include <cstdint>
#include <functional>
#include <glm/glm.hpp>
#include <map>
#include <string>
#include <unordered_map>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/types/span.h"
#include "server/bake/bake.h"
#include "server/bake/bake_record.h"
#include "server/bake/change_bound.h"
#include "server/bake/direct_light_pass.h"
#include "server/bake/gbuffer_pass.h"
#include "server/bake/octree/surfel.h"
#include "server/bake/shadow_cache.h"
#include "server/bake/surfel_cache.h"
#include "server/bake/tiles.h"
#include "server/gpu/context.h"
#include "server/gpu/pipeline.h"

namespace cloudgi {

// True when a bake needs the indirect stage: bounces > 0 or a non-black sky.
bool NeedsIndirect(const BakeInput& input);

// Side of a model's indirect (surfel) raster for a lightmap of side `lightmap_size`:
// full = round(lightmap_size · indirect_resolution_scale), at least 4; with `scale` < 1 (the
// coarse cloud's kCoarseCloudScale) round(full · scale), never below min(full, 4).
int IndirectSizeFor(int lightmap_size, const BakeSettings& settings, float scale = 1.0f);

// Samples per surfel per axis of a surfel raster of side `size`: a surfel stands for its whole
// footprint, so its radiosity needs the footprint's mean irradiance, not the value at its
// centre (next to a light, e.g. a ceiling 0.1 m below a bulb, the two differ by tens of percent
// and the error goes straight into the bounce). At most kChunkSamples per side in all, 4 at most.
int SurfelSupersample(int size);

// One texel of the CPU raster of a model's TEXCOORD_1 triangles (centre sampling, the same
// top-left rule as the overlap check): the world area the texel stands for,
// (world triangle area / UV triangle area) · (1/size)², and the primitive that covers it.
struct TexelArea {
  float area = 0.0f;       // m²; 0 where no triangle covers the centre
  int32_t primitive = -1;  // index into mesh.primitives, -1 = uncovered
};
// size x size texels, row-major, v down (texel (x, y) centre at ((x + ½)/size, (y + ½)/size)).
std::vector<TexelArea> RasteriseTexelAreas(const MeshData& mesh, const glm::mat4& world, int size);

// Sun shadow masks of one model's surfel G-buffer, for DirectLightPass::Run: fills `images` (kept
// alive by the caller) and `masks` (light id -> image). Null: suns light the surfels unshadowed.
using SunMaskFn = std::function<absl::Status(const Model& model, const GBuffer& gbuffer,
                                             std::vector<gpu::Image>* images,
                                             std::map<std::string, const gpu::Image*>* masks)>;

// Options of the interpolation from surfels to lightmap samples.
struct InterpolationOptions {
  int k = 8;                      // nearest surfels blended
  float min_normal_dot = 0.7f;    // dot(n, n_s) a surfel needs to count
  float normal_power = 4.0f;      // w = dot(n, n_s)^p / (d² + ε)
  float search_radius_cells = 3;  // grid cells searched around the sample, each way
  // A surfel of another model than the sample's counts only within this fraction of the surfel
  // spacing of the sample's tangent plane: coplanar models that touch blend across their
  // border, but a parallel surface just behind a thin wall (a sunlit ground 10 cm under a
  // sealed room's floor) never leaks in. Surfels of the sample's own model need only agree in
  // normal.
  float other_model_plane_spacing = 0.05f;
};

// The coarse whole-scene point cloud of a tiled bake (issue 5): surfels of every model on
// rasters of kCoarseCloudScale × the indirect raster side (a quarter of the surfels), bounced
// through the whole scene once per bake.
inline constexpr float kCoarseCloudScale = 0.5f;
// Its bounces gather in parts (ComputeCoarse), a row of tiles at a time until a part holds this
// many surfels (TileRuns): the 1 km² city's 21,000 in 8 parts, one per row of 128 m tiles. A
// part per tile cost its solve 9 s more than the whole world at once (64 trees, 64 small
// gathers); a part per row costs what the machine's drift hides.
inline constexpr int64_t kCoarsePartSurfels = 4096;
class ParkedCloud;  // parked_cloud.h

// A coarse cloud as the far field reads it: spans over memory it does not own (a CoarseCloud's
// vectors, or a ParkedCloud's mapping).
struct CoarseView {
  absl::Span<const Surfel> surfels;
  absl::Span<const int32_t> models;
  std::vector<absl::Span<const glm::vec3>> radiosity;  // [bounce - 1][surfel], lm/m²
};

// Tiles see the world beyond their margin through it, bounce k with the radiosity the coarse
// solve's bounce k saw (B_{k−1}: a tile's first bounce must not see light bounced already).
struct CoarseCloud {
  std::vector<Surfel> surfels;
  std::vector<int32_t> models;                    // scene-order model index per surfel
  std::vector<std::vector<glm::vec3>> radiosity;  // [bounce - 1][surfel], lm/m²

  // The surfels, model indices and radiosity as raw bytes (for digests: bit for bit), in that
  // order: ParkedCloud's file holds the same bytes.
  std::string RawBytes() const;
  CoarseView View() const;
  int64_t Bytes() const {
    return static_cast<int64_t>(
        surfels.size() * (sizeof(Surfel) + sizeof(int32_t) + radiosity.size() * sizeof(glm::vec3)));
  }
};

// One tile's part of a tiled bake: fine surfels for `nearby` (scene-order model indices), the
// rest of the world from `coarse`. With `cache`, surfels come from it (made on first use);
// afterwards `release` (models this tile is the last to need) leave it and `spill` (models a
// later tile needs, but not the next) wait in its file (SurfelCache::Settle).
struct TileScope {
  std::vector<size_t> nearby;
  const ParkedCloud* coarse = nullptr;  // mapped while the tile merges its far field
  SurfelCache* cache = nullptr;
  std::vector<size_t> release;
  std::vector<size_t> spill;
  // The models the tile bakes: the last bounce gathers only at their surfels and the
  // neighbours' their texels can blend in (the interpolation's reach); the margin's only light
  // them.
  std::vector<size_t> owned;
  // A tile of a tiled bake, not an untiled incremental bake's one scope: freed heap goes back
  // to the kernel before its gathers (free_heap.h).
  bool tiled = false;
  // Incremental bakes (incremental.h): a surfel of an owned model that was not edited keeps its
  // recorded light while the bound on its irradiance change stays below the threshold; it is
  // then a fixed source (its recorded B per bounce, moved by the change of its own B₀), not
  // gathered at. Null: every surfel is gathered.
  struct Keep {
    std::map<size_t, const RecordedModel*> earlier;  // by scene index: unedited owned models
    // Edited owned models' earlier records: their old surfels pair with the new ones as change
    // sources (new B = new B₀ + the old B − old B₀ until gathered).
    std::map<size_t, const RecordedModel*> edited;
    const ChangeBound* edits = nullptr;  // EditSources of every change not in this tile
    double bounce = 1;                   // InterreflectionFactor
    std::map<size_t, double> reference;  // lux: mean irradiance, at least IrradianceFloor
    float threshold = 0;                 // settings.reuse_threshold
  };
  const Keep* keep = nullptr;
};

// Surfels and their indirect irradiance, with a uniform grid for K-nearest queries (CPU).
class IndirectLight {
 public:
  // Surfels of every model (scene order), then `settings.bounces` gathers (at least one when
  // the sky is not black). `lightmap_sizes[i]` is the i-th model's lightmap side. With `tile`:
  // surfels of tile->nearby only, lit in every bounce also by the coarse cloud's surfels of the
  // other models (fixed radiosity, not gathered at). `recorded` (may be null) receives, by
  // scene-order index, the surfels and per-bounce radiosity of the models it bakes (the tile's
  // owned ones, else all) for the bake record (server/bake/incremental.h).
  static absl::StatusOr<IndirectLight> Compute(
      const gpu::Context& ctx, const GBufferPass& gbuffer_pass, const DirectLightPass& direct_pass,
      TextureCache& textures, const BakeInput& input, ShadowMapCache& shadows,
      const std::vector<int>& lightmap_sizes, const BakeProgressFn& progress,
      const SunMaskFn& sun_masks = nullptr, const TileScope* tile = nullptr,
      std::map<size_t, RecordedModel>* recorded = nullptr);

  // The coarse whole-scene cloud of a tiled bake: surfels of every model, made tile by tile
  // (a tile's owned models: the lamps that reach them are mostly the same), then bounced in
  // parts: each bounce gathers at the surfels of a row of tiles at a time (at most a few
  // thousand), which see the coarse surfels within those tiles' margins as they are and the
  // rest merged into a far field (far_field.h), so that the solve's memory does not grow with
  // the world.
  static absl::StatusOr<CoarseCloud> ComputeCoarse(
      const gpu::Context& ctx, const GBufferPass& gbuffer_pass, const DirectLightPass& direct_pass,
      TextureCache& textures, const BakeInput& input, const std::vector<Tile>& tiles,
      ShadowMapCache& shadows, const std::vector<int>& lightmap_sizes,
      const BakeProgressFn& progress, const SunMaskFn& sun_masks = nullptr);

  // Builds the interpolation grid over given surfels, their E_indirect (lux) and the scene-order
  // index of each one's model (empty: all of one unnamed model; tests).
  static absl::StatusOr<IndirectLight> FromSurfels(const gpu::Context& ctx,
                                                   std::vector<Surfel> surfels,
                                                   std::vector<glm::vec3> indirect,
                                                   std::vector<int32_t> models = {});

  // E_indirect (lux) at a point with unit normal n on model `model` (scene-order index, -1 =
  // any): the K nearest agreeing surfels weighted by normal agreement and distance, else the
  // nearest with any agreement, else 0 (other models' surfels: see other_model_plane_spacing;
  // surfels inside closed geometry count only when no other surfel is found).
  glm::vec3 Interpolate(const glm::vec3& p, const glm::vec3& n, int32_t model = -1) const;

  // Adds E_indirect / π to the rgb of every covered sample (w > 0) of `radiance` (RGBA32F,
  // GENERAL, the size of `gbuffer`), before down-sampling and the gutter: one value per texel
  // (gbuffer.supersample² samples), interpolated at their mean position and normal.
  // The G-buffer is read back a band of kAddBandTexelRows texel rows at a time.
  static constexpr uint32_t kAddBandTexelRows = 32;
  absl::Status AddTo(const gpu::Context& ctx, absl::string_view what, int32_t model,
                     const GBuffer& gbuffer, const gpu::Image& radiance) const;
  // Texel rows per band in AddTo (0 restores kAddBandTexelRows). Tests only.
  static void SetBandTexelRowsForTesting(uint32_t rows);

  const std::vector<Surfel>& surfels() const { return surfels_; }
  const std::vector<glm::vec3>& indirect() const { return indirect_; }  // lux per surfel
  InterpolationOptions& options() { return options_; }

 private:
  absl::Status CreatePipeline(const gpu::Context& ctx);
  void BuildGrid();
  glm::vec3 Interpolate(const glm::vec3& p, const glm::vec3& n, int32_t model,
                        bool skip_inside) const;
  int64_t CellKey(const glm::ivec3& c) const;

  std::vector<Surfel> surfels_;
  std::vector<glm::vec3> indirect_;
  std::vector<int32_t> models_;  // per surfel; empty = one model
  std::vector<bool> inside_;     // per surfel: inside closed geometry (not interpolated); or empty
  InterpolationOptions options_;
  glm::vec3 grid_lo_{0.0f};
  float cell_ = 1.0f;     // m
  float eps2_ = 1e-6f;    // m², ε of the weight: (half a surfel spacing)²
  float spacing_ = 1.0f;  // m: sqrt(mean surfel area)
  std::unordered_map<int64_t, std::vector<uint32_t>> grid_;  // cell -> surfels, index order
  struct AddPipeline;                 // the add_indirect kernel, once per context
  const AddPipeline* add_ = nullptr;  // owned by the context (gpu::Context::Cached)
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_INDIRECT_H_
