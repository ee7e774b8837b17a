// The baker's entry point: plain structs in, lightmaps out (design §4). No protobuf, no gRPC.
#ifndef CLOUDGI_SERVER_BAKE_BAKE_H_
#define CLOUDGI_SERVER_BAKE_BAKE_H_

#include <cstdint>
#include <functional>
#include <glm/glm.hpp>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/image_io.h"
#include "common/lightmap.h"
#include "common/mesh_blob.h"
#include "common/scene.h"
#include "server/bake/bake_record.h"
#include "server/bake/mesh_source.h"
#include "server/store/derived_cache.h"

namespace cloudgi {

struct BakeInput {
  Scene scene;
  std::map<std::string, MeshData> meshes;  // by mesh digest hash
  // The meshes not in `meshes`, loaded as the bake reads them (mesh_source.h); its cache is
  // sized by the bake's plan. Null: every mesh is in `meshes`. Not owned.
  MeshSource* mesh_source = nullptr;
  std::map<std::string, Image8> textures;  // decoded, by texture digest hash
  BakeSettings settings;
  // An earlier bake of the same scene and settings (server/bake/incremental.h): the bake
  // re-bakes only what the changes since it reach, unless settings.exact. Not owned.
  const BakeBase* base = nullptr;
  // Shadow maps rendered by earlier bakes (server/store/derived_cache.h), by the digest of what
  // they depend on: taken instead of rendering, and stored when rendered. Null: none. Not owned.
  const DerivedCache* derived = nullptr;
  // Set: takes each baked model's finished lightmap (after the seams) as soon as it is final,
  // once, in no fixed order, and BakeOutput::lightmaps stays empty, so that a world's lightmaps
  // are never held together (a tiled bake reads them one by one from its spill file, holding
  // only the seam neighbours being stitched). An error it returns ends the bake with it.
  std::function<absl::Status(Lightmap lightmap)> lightmap_sink;
  // Set: takes every model's record entry (what an incremental bake of a later revision starts
  // from), once, in scene (id) order, after the lightmaps, and BakeOutput::record stays empty:
  // EncodeBakeRecordHeader(models) and each EncodeBakeRecordEntry in that order are
  // EncodeBakeRecord's bytes. An error it returns ends the bake with it.
  std::function<absl::Status(const std::string& model_id, RecordedModel entry)> record_sink;
};

// The mesh of `model`: from input.meshes, else from input.mesh_source. Errors name the model and
// its mesh; a source's keep their code.
absl::StatusOr<std::shared_ptr<const MeshData>> MeshOf(const BakeInput& input, const Model& model);

struct BakeWarning {
  std::string entity_id;  // model/material/light id the warning is about
  std::string message;
};

// How the bake was cut up and what it expected to hold (server/bake/memory_plan.h).
struct BakePlanSummary {
  bool tiled = false;
  float tile_size = 0, tile_margin = 0;  // metres (tiled)
  int tiles = 1;
  bool sun_on_disk = false;        // sun shadow maps in temporary files (over the budget)
  int64_t memory_budget = 0;       // bytes
  int64_t estimated_peak = 0;      // bytes
  std::string estimate;            // the estimate's breakdown, for logs
  int64_t coarse_surfels = 0;      // surfels of the coarse whole-scene cloud (tiled)
  int64_t coarse_cloud_bytes = 0;  // what the cloud holds for the whole bake (tiled)
  // Point and spot shadow maps rendered (a map evicted from the pool and needed again counts
  // again) and the most bytes they held at once (shadow_cache.h).
  int64_t shadow_renders = 0;
  int64_t shadow_peak_bytes = 0;
  // The most lightmaps the seams held at once, and their bytes (StitchSeamsInOrder; 0 without
  // seams): what the end of the bake holds of them with a lightmap_sink.
  int64_t seam_held_lightmaps = 0;
  int64_t seam_held_bytes = 0;
};

// One tile of the bake, as an independent job (server/bake/tile_digest.h).
struct BakeTileRecord {
  glm::ivec2 cell{0};
  std::vector<std::string> owned;  // model ids whose lightmaps it bakes, scene order
  std::string near_digest;         // its nearby models, their lights and casters, settings
  std::string inputs_digest;       // near + the far field: equal digests, equal lightmaps
};

// A model whose earlier lightmap an incremental bake keeps.
struct ReusedLightmap {
  std::string model_id;
  std::string baked_in;  // the revision whose bake made it
  double bound = 0;      // relative irradiance change bound accumulated since then
};

struct BakeOutput {
  // One per model baked, in scene.models order: every model, except the reused ones of an
  // incremental bake. Empty when the input has a lightmap_sink.
  std::vector<Lightmap> lightmaps;
  std::vector<ReusedLightmap> reused;  // scene order
  std::string base_revision;           // incremental: the revision it started from
  std::string device;                  // the Vulkan device it ran on
  BakeRecord
      record;  // what the next incremental bake needs (every model); empty with a record_sink
  std::vector<BakeWarning> warnings;
  int64_t texels = 0;
  BakePlanSummary plan;
  std::vector<BakeTileRecord> tiles;  // in the order they were baked
};

struct BakeProgress {
  std::string stage;    // "gbuffer", "direct", "gutter", ...
  double fraction = 0;  // 0..1 of the whole bake
  std::string message;  // e.g. the model being baked
  // A tiled bake's tiles finished and planned, on every event (0 / 0 untiled).
  int tiles_done = 0, tiles_total = 0;
};
using BakeProgressFn = std::function<void(const BakeProgress&)>;

// A Vulkan device with every pipeline a bake uses compiled, made before a job is known (the
// standby worker, server/worker/worker.h). Open() creates the device and the passes, then runs
// a small warm-up bake (dropped) so that the kernels compiled on first use are ready too: a
// bake given one skips the ~0.25 s of set-up that lavapipe spends per process. It carries no
// scene data from one bake to the next; one bake at a time.
class WarmDevice {
 public:
  struct State;  // server/bake/bake_model.h
  static absl::StatusOr<WarmDevice> Open();
  WarmDevice(WarmDevice&& other) noexcept;
  WarmDevice& operator=(WarmDevice&& other) noexcept;
  ~WarmDevice();
  State& state() const { return *state_; }

 private:
  explicit WarmDevice(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

// Bakes every model of `input.scene`, on `device` when given (else on a device of its own).
// Returns INVALID_ARGUMENT naming the entity for bad scene data, UNAVAILABLE when no Vulkan
// device can be opened. Deterministic: the same input gives bit-identical lightmaps, warm
// device or not.
absl::StatusOr<BakeOutput> Bake(const BakeInput& input, const BakeProgressFn& progress,
                                WarmDevice* device = nullptr);

// Lightmap side length for a model (square lightmaps). The one place the rule lives:
//   settings.resolution > 0            -> resolution
//   model.lightmap_size > 0            -> that size
//   else density = model.texel_density or settings.texel_density (texels/m), and
//        size = ceil(sqrt(world area / UV utilisation) * density), where UV utilisation is the
//        fraction of [0,1]^2 the TEXCOORD_1 triangles cover. The covered texels are then
//        utilisation * size^2 = area * density^2, i.e. ~density texels per metre on the surface.
//        (Design §2 writes area * utilisation; dividing is what keeps the density honest.)
//   rounded up to a multiple of 4, clamped to [min_size, max_size].
int LightmapSizeFor(const Model& model, const MeshData& mesh, const BakeSettings& settings);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_BAKE_H_
