#include "server/bake/memory_plan.h"

#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/machine.h"
#include "common/status_macros.h"
#include "server/bake/bake_model.h"
#include "server/bake/indirect.h"
#include "server/bake/lights.h"
#include "server/bake/octree/surfel.h"
#include "server/bake/sun_shadow.h"
#include "server/bake/uv_analysis.h"

namespace cloudgi {
namespace {

constexpr int64_t kMiB = int64_t{1} << 20;

// The process with its Vulkan instance, device and every pass's pipelines, before any scene:
// measured on lavapipe, whose LLVM is most of it, with Mesa's shader cache off (every pipeline
// compiled afresh, as on a new machine: 5–16 MiB more than with a warm cache). cloudgi-worker
// baking the bundled Cornell box peaked at 152 and 158 MiB (142 with the cache) where this
// estimate's other terms are 36 MiB: a runtime of up to ~122 MiB; `bench_tiles --quick` at 116
// with 18 MiB of them. 160 MiB leaves ~38 MiB over that (docs/tiles.md, "The plan").
constexpr int64_t kRuntimeBytes = 160 * kMiB;
// A surfel gathered at: its copies in the solve, its receiver, its node share of the octree
// (CPU and GPU), the gather's per-receiver buffers, the interpolation grid that keeps it.
constexpr int64_t kBytesPerReceiver = 3 * 1024;
// A surfel only seen (a tile's far field): its copies in the solve and its share of the octree.
constexpr int64_t kBytesPerSource = 1024;
// A fine surfel kept between tiles (SurfelCache): Surfel, E_direct, the map's share.
constexpr int64_t kBytesPerCachedSurfel = sizeof(Surfel) + 12 + 8;
// A G-buffer sample in flight: 4 RGBA32F G-buffer images, radiance, a sun mask (R32F).
constexpr int64_t kBytesPerSample = 5 * 16 + 4;
// A surfel raster's sample: the G-buffer and radiance on the GPU, and their 5 downloads.
constexpr int64_t kBytesPerSurfelSample = 2 * 5 * 16;
// The indirect light added to a chunk (IndirectLight::AddTo): per sample of a band of rows, its
// position and normal read back and copied; per texel, the light on the CPU and on the GPU.
constexpr int64_t kBytesPerAddBandSample = 4 * 16;
constexpr int64_t kBytesPerAddTexel = 2 * 16;
// A finished lightmap texel: RGB half in the output, and once more while it is encoded.
constexpr int64_t kBytesPerLightmapTexel = 2 * 3 * 2;
// Covered texels of a UV layout are utilisation × size², plus the partly covered texels on the
// charts' borders: this much more, and a few per model.
constexpr double kCoverageSlack = 1.15;
// Tile sides tried, largest first, when the bake does not fit untiled (those at least as wide
// as the margin).
constexpr float kTileLadder[] = {1024, 512, 256, 128, 64, 32, 16, 8};

double Mib(int64_t bytes) { return static_cast<double>(bytes) / static_cast<double>(kMiB); }

// Surfels of a model on a raster of side `side` whose layout covers `utilisation` of it.
int64_t CoveredTexels(int side, double utilisation) {
  return static_cast<int64_t>(std::ceil(kCoverageSlack * utilisation * side * side)) + 4;
}

// What the plan needs per model, computed once.
struct ModelCost {
  int64_t fine = 0, coarse = 0;  // surfels
  int64_t raster = 0;            // bytes of its largest raster in flight
};

class Planner {
 public:
  Planner(const BakeInput& input, const std::vector<int>& sizes, const std::vector<Bounds>& bounds,
          const std::vector<ModelExtent>& extents, const std::vector<MeshFacts>& facts)
      : input_(input), bounds_(bounds), extents_(extents) {
    const BakeSettings& s = input.settings;
    // While a raster is lit, one chunk of a shadowed sun's map uploads for its mask at a time.
    int64_t sun_mask = 0;
    for (const auto& [id, light] : input.scene.lights) {
      if (light.type == LightType::kDirectional && light.casts_shadows) {
        sun_mask = kSunMaskChunkBytes;
      }
    }
    size_t i = 0;
    std::set<std::string> streamed;  // mesh hashes the source holds
    for (const auto& [id, model] : input.scene.models) {
      const double utilisation = facts[i].uv_area;
      const bool from_source = !input.meshes.count(model.mesh.hash);
      streamed_.push_back(from_source ? facts[i].bytes : 0);
      if (from_source && streamed.insert(model.mesh.hash).second) {
        streamed_total_ += facts[i].bytes;
      }
      hashes_.push_back(&model.mesh.hash);
      const int size = sizes[i++];
      ModelCost c;
      c.fine = CoveredTexels(IndirectSizeFor(size, s), utilisation);
      c.coarse = CoveredTexels(IndirectSizeFor(size, s, kCoarseCloudScale), utilisation);
      const int64_t samples = static_cast<int64_t>(size) * s.supersample;
      const int64_t chunk = std::min<int64_t>(samples, BakeSettings::kChunkSamples);
      const int64_t surfel_side = static_cast<int64_t>(IndirectSizeFor(size, s)) *
                                  SurfelSupersample(IndirectSizeFor(size, s));
      const int64_t band =
          std::min<int64_t>(chunk, int64_t{IndirectLight::kAddBandTexelRows} * s.supersample);
      const int64_t chunk_texels = (chunk + s.supersample - 1) / s.supersample;
      const int64_t add = NeedsIndirect(input) ? chunk * band * kBytesPerAddBandSample +
                                                     chunk_texels * chunk_texels * kBytesPerAddTexel
                                               : 0;
      c.raster = std::max(chunk * chunk * kBytesPerSample + int64_t{size} * size * 16 * 3 + add,
                          NeedsIndirect(input) ? surfel_side * surfel_side * kBytesPerSurfelSample
                                               : int64_t{0}) +
                 sun_mask;
      costs_.push_back(c);
      coarse_total_ += c.coarse;
      lightmaps_ += int64_t{size} * size * kBytesPerLightmapTexel;
    }
    // The caller's meshes. Shadow renders build their casters' corners each (CasterBatch).
    for (const auto& [hash, mesh] : input.meshes) scene_ += MeshBytes(mesh);
    for (const auto& [hash, image] : input.textures) {
      scene_ += 2 * static_cast<int64_t>(image.rgba.size());  // CPU and its upload
    }
    // Each light's map as planned (it does not depend on the tile), R32F.
    for (const auto& [id, light] : input.scene.lights) {
      const ShadowPlan p = PlanShadow(light, extents);
      if (p.faces > 0) light_bytes_[id] = int64_t{p.faces} * p.resolution * p.resolution * 4;
    }
  }

  // The point and spot maps held at once (ShadowMapCache): untiled, every map as fitted into
  // kShadowTexelBudget; tiled, at most the pool. Plus the depth buffer of the largest, which
  // the cache keeps for the next render.
  int64_t ShadowBytes(bool pooled) const {
    int64_t sum = 0, largest = 0;
    for (const auto& [id, bytes] : light_bytes_) {
      sum += bytes;
      largest = std::max(largest, bytes);
    }
    const int64_t cap = pooled ? std::max(kShadowPoolBytes, largest) : kShadowTexelBudget * 4;
    return std::min(sum, cap) + largest;
  }

  // The sun caches as planned under `cache_bytes` (shared equally, as RenderSuns shares it),
  // and the largest tile being rendered (R32F distance and D32 depth) before its read-back.
  struct SunCost {
    int64_t cache = 0, render = 0;
  };
  SunCost Sun(int64_t cache_bytes) const {
    SunCost cost;
    int64_t suns = 0;
    for (const auto& [id, light] : input_.scene.lights) {
      suns += light.type == LightType::kDirectional && light.casts_shadows;
    }
    for (const auto& [id, light] : input_.scene.lights) {
      if (light.type != LightType::kDirectional || !light.casts_shadows) continue;
      const SunShadowPlan p = PlanSunShadow(light, extents_, cache_bytes / suns);
      cost.cache += p.Bytes();
      // One batch of blocks: R32F + D32 images and the staging buffer, 12 bytes a texel.
      const int64_t b = SunBlockSize();
      const int64_t blocks = ((p.width + b - 1) / b) * ((p.height + b - 1) / b);
      cost.render = std::max(cost.render, 12 * std::min<int64_t>(blocks, kSunBlockBatch) * b * b);
    }
    return cost;
  }

  // BakePlan::mesh_cache_bytes for these tiles.
  int64_t MeshCacheBytes(const std::vector<Tile>& tiles, bool tiled) const {
    if (streamed_total_ == 0) return 0;
    if (!tiled) return streamed_total_;
    int64_t largest = 0;
    for (const Tile& tile : tiles) {
      std::set<std::string> hashes;
      int64_t bytes = 0;
      for (const size_t m : tile.nearby) {
        if (streamed_[m] > 0 && hashes.insert(*hashes_[m]).second) bytes += streamed_[m];
      }
      largest = std::max(largest, bytes);
    }
    return std::min(streamed_total_, std::max(kMinMeshCacheBytes, 2 * largest));
  }

  // The estimate without the sun cache for one candidate (tile_size 0 = untiled), whose mesh
  // source keeps `mesh_cache` bytes (MeshCacheBytes).
  MemoryEstimate Estimate(const std::vector<Tile>& tiles, bool tiled, int64_t mesh_cache) const {
    MemoryEstimate e;
    e.runtime = kRuntimeBytes;
    e.scene = scene_ + mesh_cache;
    e.shadow_maps = ShadowBytes(tiled);
    e.lightmaps = lightmaps_;
    for (const ModelCost& c : costs_) e.raster = std::max(e.raster, c.raster);
    if (!NeedsIndirect(input_)) return e;
    const int64_t bounces = std::max(1, input_.settings.bounces);
    int64_t fine_total = 0;
    for (const ModelCost& c : costs_) fine_total += c.fine;
    const bool incremental = input_.base && !input_.settings.exact;
    e.records = fine_total * static_cast<int64_t>(sizeof(Surfel) + 17 + 12 * bounces) *
                (incremental ? 2 : 1);
    // What a tiled bake's spill file keeps (bake.cc): the lightmaps, and the records of a bake
    // whose later rounds do not read them.
    e.lightmaps_spilled = tiled;
    e.records_spilled = tiled && !incremental;
    e.records_streamed = e.records_spilled && input_.record_sink != nullptr;
    if (tiled) {
      e.coarse_cloud = coarse_total_ * static_cast<int64_t>(sizeof(Surfel) + 4 + 12 * bounces);
      // The coarse solve runs in parts (IndirectLight::ComputeCoarse): the whole set held
      // (Surfel, E_direct, model, flags, E, the radiosity seen per bounce), and one part's
      // near surfels as receivers and sources at a time, with its far field (at most the
      // coarse cloud, as a tile's).
      std::vector<int64_t> counts;
      for (const Tile& tile : tiles) {
        counts.push_back(0);
        for (const size_t m : tile.owned) counts.back() += costs_[m].coarse;
      }
      int64_t part = 0;
      for (const TileRun& run : TileRuns(tiles, counts, kCoarsePartSurfels)) {
        int64_t near = 0;
        for (const size_t m : run.nearby) near += costs_[m].coarse;
        part = std::max(part, near);
      }
      e.coarse_solve =
          coarse_total_ * static_cast<int64_t>(sizeof(Surfel) + 12 + 4 + 2 + 12 + 12 * bounces) +
          part * kBytesPerReceiver + coarse_total_ * kBytesPerSource;
    }
    for (size_t t = 0; t < tiles.size(); ++t) {
      int64_t fine = 0;
      for (const size_t m : tiled ? tiles[t].nearby : tiles[t].owned) fine += costs_[m].fine;
      // A tiled bake's cache (SurfelCache) holds, during tile t, the fine surfels of the tile's
      // own nearby models: the others wait in its file or have left.
      const int64_t cached = tiled ? fine * kBytesPerCachedSurfel : 0;
      // The far field is at most the coarse cloud (far_field.h merges most of it).
      e.tile_solve = std::max(e.tile_solve, fine * kBytesPerReceiver + cached +
                                                (tiled ? coarse_total_ * kBytesPerSource : 0));
    }
    return e;
  }

 private:
  const BakeInput& input_;
  const std::vector<Bounds>& bounds_;
  const std::vector<ModelExtent>& extents_;
  std::vector<ModelCost> costs_;
  std::map<std::string, int64_t> light_bytes_;  // point/spot light id -> its map's bytes
  int64_t coarse_total_ = 0, lightmaps_ = 0, scene_ = 0;
  // Per model: MeshFacts::bytes of a mesh from the source (0: the caller holds it); its hash.
  std::vector<int64_t> streamed_;
  std::vector<const std::string*> hashes_;
  int64_t streamed_total_ = 0;  // of the distinct meshes
};

// The median lightmap density (texels/m) of the models, for the default margin.
double MedianDensity(const BakeInput& input, const std::vector<MeshFacts>& facts) {
  std::vector<double> d;
  for (const MeshFacts& f : facts) d.push_back(f.density);
  if (d.empty()) return input.settings.texel_density;
  std::nth_element(d.begin(), d.begin() + static_cast<ptrdiff_t>(d.size() / 2), d.end());
  return d[d.size() / 2];
}

}  // namespace

std::string MemoryEstimate::Describe() const {
  std::string terms =
      absl::StrFormat("runtime %.0f + scene %.0f + shadow maps %.0f + sun cache %.0f", Mib(runtime),
                      Mib(scene), Mib(shadow_maps), Mib(sun_cache));
  if (!lightmaps_spilled) absl::StrAppendFormat(&terms, " + lightmaps %.0f", Mib(lightmaps));
  absl::StrAppendFormat(&terms, " + coarse cloud %.0f", Mib(coarse_cloud));
  if (!records_spilled) absl::StrAppendFormat(&terms, " + bake records %.0f", Mib(records));
  absl::StrAppendFormat(&terms,
                        " + max(coarse solve %.0f, largest tile %.0f) + largest raster %.0f MiB",
                        Mib(coarse_solve), Mib(tile_solve), Mib(raster));
  if (!lightmaps_spilled && !records_spilled) {
    return absl::StrFormat("%.0f MiB: %s", Mib(Peak()), terms);
  }
  return absl::StrFormat(
      "%.0f MiB: through the tiles %.0f MiB (%s; lightmaps%s in the spill file), at the end %.0f "
      "MiB (runtime, scene and maps as above, lightmaps %.0f, bake records %.0f MiB)",
      Mib(Peak()), Mib(Tiles()), terms, records_spilled ? " and bake records" : "", Mib(End()),
      Mib(lightmaps), Mib(records_streamed ? 0 : records));
}

int64_t DefaultBakeMemoryBudget() {
  rlimit as{};
  const bool limited = getrlimit(RLIMIT_AS, &as) == 0 && as.rlim_cur != RLIM_INFINITY;
  return DefaultMemoryBudget(limited ? static_cast<int64_t>(as.rlim_cur) : 0);
}

float DefaultTileMargin(double texel_density, const BakeSettings& settings) {
  const double spacing =
      1.0 / std::max(1e-6, texel_density * settings.indirect_resolution_scale * kCoarseCloudScale);
  return static_cast<float>(std::max(8.0, 4.0 * spacing));
}

absl::StatusOr<SceneFacts> ReadSceneFacts(const BakeInput& input) {
  SceneFacts f;
  const BakeSettings& s = input.settings;
  // Held through the bake: sized once, not grown to up to twice the scene's models.
  const size_t n = input.scene.models.size();
  f.models.reserve(n), f.sizes.reserve(n), f.bounds.reserve(n), f.extents.reserve(n);
  f.meshes.reserve(n);
  for (const auto& [id, model] : input.scene.models) {
    ASSIGN_OR_RETURN(const std::shared_ptr<const MeshData> held, MeshOf(input, model));
    const MeshData& mesh = *held;
    const int size = LightmapSizeFor(model, mesh, s);
    const double density = LightmapDensity(model, mesh, size, s.texel_density);
    f.models.push_back(&model);
    f.sizes.push_back(size);
    f.bounds.push_back(WorldBounds(mesh.positions, model.world));
    f.extents.push_back({&model, f.bounds.back(), ShadowSamplesPerTexel(s) * density});
    f.meshes.push_back({std::min(1.0, UvArea(mesh)), density, MeshBytes(mesh)});
  }
  return f;
}

absl::StatusOr<BakePlan> PlanBake(const BakeInput& input, const SceneFacts& facts) {
  const BakeSettings& s = input.settings;
  const std::vector<Bounds>& bounds = facts.bounds;
  const Planner planner(input, facts.sizes, bounds, facts.extents, facts.meshes);
  BakePlan plan;
  plan.memory_budget =
      s.memory_budget_bytes > 0 ? s.memory_budget_bytes : DefaultBakeMemoryBudget();
  const Planner::SunCost sun = planner.Sun(s.sun_shadow_cache_bytes);
  const int64_t sun_wanted = sun.cache + sun.render, sun_render = sun.render;
  const bool indirect = NeedsIndirect(input);
  const float margin =
      s.tile_margin > 0 ? s.tile_margin : DefaultTileMargin(MedianDensity(input, facts.meshes), s);

  // Candidates: the tile size asked for, or untiled and then the ladder.
  std::vector<float> candidates;
  if (indirect && s.tile_size > 0) {
    candidates.push_back(s.tile_size);
  } else {
    candidates.push_back(0.0f);
    // Tiles narrower than their margin hardly shrink what a tile holds: (size + 2 margin)².
    for (const float size : kTileLadder) {
      if (indirect && size >= margin) candidates.push_back(size);
    }
  }
  // First choice: the first candidate that fits with the sun maps in memory at the resolution
  // asked. Else the refusal names the cheapest candidate.
  std::vector<BakePlan> plans;
  for (const float size : candidates) {
    BakePlan p = plan;
    p.margin = margin;
    p.tiled = size > 0;
    if (p.tiled) {
      p.tile_size = size;
      p.tile_margin = margin;
      p.tiles = PlanTiles(bounds, size, margin, s.tile_origin);
    } else {
      p.tiles.push_back({});
      for (size_t m = 0; m < bounds.size(); ++m) p.tiles.back().owned.push_back(m);
    }
    p.mesh_cache_bytes = planner.MeshCacheBytes(p.tiles, p.tiled);
    p.memory = planner.Estimate(p.tiles, p.tiled, p.mesh_cache_bytes);
    if (p.memory.Peak() + sun_wanted <= p.memory_budget) {
      p.sun_cache_bytes = s.sun_shadow_cache_bytes;
      // A tiled bake's memory is set by its tile, not by the world (design §4): sun maps over
      // kSunResidentBytes live in the temporary file even when the budget could hold them.
      const int64_t resident = s.sun_resident_bytes == 0
                                   ? kSunResidentBytes
                                   : std::max<int64_t>(s.sun_resident_bytes, 0);
      p.sun_on_disk = p.tiled && sun.cache > resident;
      p.memory.sun_cache = p.sun_on_disk ? sun_render : sun_wanted;
      return p;
    }
    plans.push_back(std::move(p));
  }
  // Second: the sun maps at the resolution asked, in temporary files (sun_shadow.h DepthStore):
  // only the blocks being rendered stay resident.
  for (BakePlan& p : plans) {
    if (sun_wanted == 0 || p.memory.Peak() + sun_render > p.memory_budget) continue;
    p.sun_cache_bytes = s.sun_shadow_cache_bytes;
    p.sun_on_disk = true;
    p.memory.sun_cache = sun_render;
    return p;
  }
  // No third choice of coarser maps in memory: a map of the least size worth making (1024²)
  // is rendered in the same batch of blocks as the full map on disk, and holds its texels too.
  // A bake that wants a coarser sun sets BakeSettings::sun_shadow_cache_bytes.
  BakePlan& p = *std::min_element(
      plans.begin(), plans.end(),
      [](const BakePlan& a, const BakePlan& b) { return a.memory.Peak() < b.memory.Peak(); });
  p.memory.sun_cache = sun_wanted;
  std::string what = "the bake";
  if (p.tiled) {
    what = absl::StrFormat("the bake in tiles of %g m (margin %g m, %d tiles)", p.tile_size,
                           p.tile_margin, static_cast<int>(p.tiles.size()));
  }
  return absl::ResourceExhaustedError(absl::StrFormat(
      "%s needs about %s, over the memory budget of %.0f MiB: raise --memory-budget%s, or lower "
      "--texel-density or --bounces",
      what, p.memory.Describe(), Mib(p.memory_budget),
      s.tile_size > 0 ? " or lower --tile-size / --margin" : ""));
}

}  // namespace cloudgi
