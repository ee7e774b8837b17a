// Bake(): validation, the UV overlap refusal and the plan with its memory check (CPU), then the
// tiled, CPU-cached maps of every shadowed sun (once per bake), then [tiled: the coarse cloud,
// then per tile] per model (in scene order) and per chunk of its super-sampled raster G-buffer
// -> [sun shadow masks] -> direct light (+ point/spot shadow maps, rendered as they are needed:
// shadow_cache.h) -> [indirect] -> down-sample, then gutter -> readback, on a Vulkan context of
// its own or on a warm device's (WarmDevice: its passes, kernels and kept shadow maps).
#include "server/bake/bake.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <set>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/check.h"
#include "common/status_macros.h"
#include "server/bake/bake_model.h"
#include "server/bake/direct_light_pass.h"
#include "server/bake/free_heap.h"
#include "server/bake/gbuffer_pass.h"
#include "server/bake/gutter_pass.h"
#include "server/bake/incremental.h"
#include "server/bake/indirect.h"
#include "server/bake/lightmap_spill.h"
#include "server/bake/lights.h"
#include "server/bake/memory_plan.h"
#include "server/bake/parked_cloud.h"
#include "server/bake/seams.h"
#include "server/bake/shadow_maps.h"
#include "server/bake/sun_shadow.h"
#include "server/bake/tile_digest.h"
#include "server/bake/tiles.h"
#include "server/bake/uv_analysis.h"
#include "server/bake/validate.h"
#include "server/gpu/commands.h"

namespace cloudgi {
namespace {

// Device memory of at least this many bytes is mapped for itself in a tiled bake, on a CPU
// device (gpu::Context::MapsMemory): the sun blocks, the shadow maps, the octree and gather
// buffers go back to the kernel when freed instead of fragmenting the heap. The 1 km² city
// (bench_tiles, docs/tiles.md): a peak of 185-186 MiB against 197-198, bit-identical
// lightmaps, a few per cent slower (each allocation's pages are fresh); at 8 MiB (the gather
// batches alone) no gain.
constexpr int64_t kMappedMemoryMinBytes = int64_t{1} << 20;

VkDeviceSize MappedMemoryMinBytes(const BakeSettings& settings, bool tiled) {
  if (settings.mapped_memory_min_bytes != 0) {
    return settings.mapped_memory_min_bytes < 0
               ? 0
               : static_cast<VkDeviceSize>(settings.mapped_memory_min_bytes);
  }
  return tiled ? kMappedMemoryMinBytes : 0;
}

}  // namespace

absl::StatusOr<BakeOutput> Bake(const BakeInput& input, const BakeProgressFn& report_progress,
                                WarmDevice* device) {
  RETURN_IF_ERROR(ValidateBakeInput(input));
  RETURN_IF_ERROR(RefuseOverlappingUvs(input));  // all models, before any GPU work
  // The plan and its memory estimate, also before any GPU work (memory_plan.h).
  ASSIGN_OR_RETURN(SceneFacts facts, ReadSceneFacts(input));
  const std::vector<int>& sizes = facts.sizes;
  const std::vector<ModelExtent>& extents = facts.extents;
  const std::vector<const Model*>& models = facts.models;
  const std::vector<Bounds>& bounds = facts.bounds;
  ASSIGN_OR_RETURN(const BakePlan plan, PlanBake(input, facts));
  std::vector<MeshFacts>().swap(facts.meshes);  // the plan's alone
  if (input.mesh_source) {
    input.mesh_source->SetCacheBytes(input.settings.mesh_cache_bytes > 0
                                         ? input.settings.mesh_cache_bytes
                                         : plan.mesh_cache_bytes);
  }
  const size_t count = input.scene.models.size();
  // Incremental (server/bake/incremental.h): round 1 re-bakes what the edits reach directly.
  const BakeBase* base = input.settings.exact ? nullptr : input.base;
  std::optional<ReusePlan> reuse;
  std::string full_reason;
  if (base) {
    reuse = PlanDirectReach(input.scene, bounds, *base, plan.margin);
    if (!reuse->full.empty()) full_reason = reuse->full, reuse.reset();
  }
  std::vector<Tile> rebake_tiles;  // the plan's own when not incremental: no copy of its lists
  if (reuse) rebake_tiles = TilesToRebake(plan, reuse->rebake);
  const std::vector<Tile>& tiles = reuse ? rebake_tiles : plan.tiles;
  // Every event carries the tiles finished so far (a tiled bake's progress per tile).
  int tiles_done = 0;
  int tiles_total = plan.tiled || reuse ? static_cast<int>(tiles.size()) : 0;
  BakeProgressFn progress;
  if (report_progress) {
    progress = [&](const BakeProgress& p) {
      BakeProgress stamped = p;
      stamped.tiles_done = tiles_done;
      stamped.tiles_total = tiles_total;
      report_progress(stamped);
    };
  }
  std::optional<gpu::Context> own_ctx;
  if (!device) {
    ASSIGN_OR_RETURN(own_ctx, gpu::Context::Create());
  }
  gpu::Context& ctx = device ? device->state().ctx : *own_ctx;
  // Scoped: a warm device's context outlives this bake.
  struct RestoreMappedMemory {
    gpu::Context& ctx;
    VkDeviceSize before;
    ~RestoreMappedMemory() { ctx.set_mapped_memory_min_bytes(before); }
  } restore_mapped{ctx, ctx.mapped_memory_min_bytes()};
  ctx.set_mapped_memory_min_bytes(MappedMemoryMinBytes(input.settings, plan.tiled));
  GiveLargeBlocksOwnPages(plan.tiled);
  if (progress) {
    progress({"setup", 0.0, absl::StrCat("Vulkan device: ", ctx.device_name())});
    progress({"plan", 0.0,
              absl::StrCat(plan.tiled ? absl::StrFormat("%d tiles of %g m, margin %g m",
                                                        static_cast<int>(plan.tiles.size()),
                                                        plan.tile_size, plan.tile_margin)
                                      : std::string("untiled"),
                           plan.sun_on_disk ? "; sun shadow maps in temporary files" : "",
                           "; estimated peak memory ", plan.memory.Describe(), " of a budget of ",
                           plan.memory_budget >> 20, " MiB")});
    if (base) {
      progress({"plan", 0.0,
                reuse ? absl::StrCat("incremental from revision ", base->revision.substr(0, 12),
                                     ": ", reuse->Count(), " of ", count,
                                     " models within the edits' direct reach")
                      : absl::StrCat("full bake: ", full_reason)});
    }
  }
  std::optional<Passes> own_passes;
  if (!device) {
    ASSIGN_OR_RETURN(own_passes, CreatePasses(ctx));
  }
  Passes& passes = device ? device->state().passes : *own_passes;
  passes.textures.Clear();  // a warm device's passes hold the last bake's textures

  BakeOutput out;
  out.device = ctx.device_name();
  out.plan.tiled = plan.tiled;
  out.plan.tile_size = plan.tile_size;
  out.plan.tile_margin = plan.tile_margin;
  out.plan.tiles = static_cast<int>(plan.tiles.size());
  out.plan.sun_on_disk = plan.sun_on_disk;
  out.plan.memory_budget = plan.memory_budget;
  out.plan.estimated_peak = plan.memory.Peak();
  out.plan.estimate = plan.memory.Describe();
  // Every shadow map (point, spot, sun) draws from the same caster geometry.
  ASSIGN_OR_RETURN(CasterGeometry casters,
                   passes.shadow.BuildCasters(ctx, input, passes.textures, extents));
  casters.derived = input.derived;
  // Point and spot shadow maps (shadow_cache.h), rendered as models need them. Untiled: every
  // map fitted together into kShadowTexelBudget, held until the end. Tiled or incremental:
  // each light planned alone, in a pool of kShadowPoolBytes, so that a tile's lamps cost the
  // same memory however many reach it.
  const bool scoped = plan.tiled || reuse;  // tiles with a far field, not one whole-scene cloud
  std::set<std::string> unshadowed;
  std::vector<ShadowPlan> fitted;
  if (!scoped) {
    std::vector<std::string> over;
    fitted = PlanShadowMaps(input.scene, extents, &over);
    unshadowed.insert(over.begin(), over.end());
  }
  ASSIGN_OR_RETURN(
      ShadowMapCache shadows,
      ShadowMapCache::Create(ctx, passes.shadow, input.scene, casters, extents,
                             scoped ? nullptr : &fitted,
                             input.settings.shadow_pool_bytes > 0 ? input.settings.shadow_pool_bytes
                                                                  : kShadowPoolBytes));
  // An incremental bake renders only the parts of the sun maps its re-baked models read.
  const auto bounds_of = [&](const std::vector<bool>& which) {
    std::vector<Bounds> of;
    for (size_t i = 0; i < which.size(); ++i) {
      if (which[i]) of.push_back(bounds[i]);
    }
    return of;
  };
  const std::vector<Bounds> first_receivers =
      reuse ? bounds_of(reuse->rebake) : std::vector<Bounds>();
  ASSIGN_OR_RETURN(std::vector<SunShadowMap> suns,
                   RenderSuns(ctx, passes, input, casters, extents, plan.sun_cache_bytes,
                              plan.sun_on_disk, reuse ? &first_receivers : nullptr, &out.warnings));
  if (progress) {
    std::string lights;
    for (const ShadowPlan& m : fitted) {
      absl::StrAppend(&lights, lights.empty() ? "" : ", ", m.light_id, " ", m.faces, "x",
                      m.resolution, "^2");
    }
    for (const SunShadowMap& m : suns) {
      absl::StrAppend(&lights, lights.empty() ? "" : ", ", m.plan.light_id, " sun ", m.plan.width,
                      "x", m.plan.height);
    }
    progress(
        {"shadows", 0.0,
         absl::StrCat(fitted.size() + suns.size(), " shadow maps",
                      scoped ? absl::StrCat(" (point and spot lights: as needed, in a pool of ",
                                            shadows.capacity() >> 20, " MiB)")
                             : "",
                      ": ", lights)});
  }
  // Indirect light (server/bake/indirect.h): surfels, bounces, then added to each model's
  // direct samples before the down-sample and the gutter. Untiled: one cloud for the whole
  // scene. Tiled (as planned, server/bake/memory_plan.h, tiles.h): a coarse whole-scene cloud once,
  // then per tile the fine surfels of the models within its margin, and that tile's models.
  // Incremental: the tiles of the re-baked models, the earlier bake's surfels as the far field.
  const SunMaskFn sun_masks = [&](const Model& m, const GBuffer& g, std::vector<gpu::Image>* images,
                                  std::map<std::string, const gpu::Image*>* masks) {
    ASSIGN_OR_RETURN(const std::shared_ptr<const MeshData> mesh, MeshOf(input, m));
    const Bounds b = WorldBounds(mesh->positions, m.world);
    images->reserve(suns.size());  // the map keeps pointers into it
    for (const SunShadowMap& sun : suns) {
      ASSIGN_OR_RETURN(gpu::Image mask, passes.sun.Mask(ctx, m.id, sun, b, g));
      images->push_back(std::move(mask));
      (*masks)[sun.plan.light_id] = &images->back();
    }
    return absl::OkStatus();
  };
  ReturnFreeHeap(plan.tiled);  // the sun maps' rendering
  const bool indirect = NeedsIndirect(input);
  // The world beyond the tiles' margins: the coarse cloud (or an incremental bake's earlier
  // surfels), parked in a file through the tiles, and its digest, which names every tile's far
  // field (tile_digest.h).
  std::optional<ParkedCloud> coarse;
  std::string coarse_digest;
  const auto park = [&](CoarseCloud cloud) -> absl::Status {
    std::string raw;
    ASSIGN_OR_RETURN(coarse, ParkedCloud::Park(cloud, &raw));
    coarse_digest = FarFieldDigest(input, raw);
    cloud = CoarseCloud();  // both gone before the heap is trimmed
    std::string().swap(raw);
    ReturnFreeHeap(plan.tiled);
    return absl::OkStatus();
  };
  if (plan.tiled && !reuse) {
    ASSIGN_OR_RETURN(CoarseCloud cloud, IndirectLight::ComputeCoarse(
                                            ctx, passes.gbuffer, passes.direct, passes.textures,
                                            input, tiles, shadows, sizes, progress, sun_masks));
    out.plan.coarse_surfels = static_cast<int64_t>(cloud.surfels.size());
    out.plan.coarse_cloud_bytes = cloud.Bytes();
    RETURN_IF_ERROR(park(std::move(cloud)));
  }
  // By scene index: the lightmaps baked and not (yet) in the spill. A tiled bake's hold one
  // model's at a time; a slot per model was 72 B × the scene's models through every tile.
  std::map<size_t, Lightmap> lightmaps;
  // A tiled bake's finished lightmaps wait in a file for the end (lightmap_spill.h).
  std::optional<LightmapSpill> spill;
  if (plan.tiled) {
    ASSIGN_OR_RETURN(spill, LightmapSpill::Create(count));
  }
  std::map<size_t, RecordedModel> recorded;  // surfels of the models baked, by scene index
  // By scene index: the tile that baked the model (the order of out.tiles), so that the seams
  // take the models in the order their tiles were baked (StitchSeamsInOrder).
  std::vector<int64_t> rank(count, 0);
  BakeRecord now;  // the record entries of the models baked so far
  size_t baked = 0;
  size_t to_bake = 0;
  for (const Tile& tile : tiles) to_bake += tile.owned.size();
  // Bakes `round` (tiles whose owned models are baked; nearby ones give fine surfels) with the
  // parked `coarse` cloud standing for the world beyond each tile's margin.
  const double bounce = base ? InterreflectionFactor(base->record) : 1.0;
  const double floor = base ? IrradianceFloor(base->record) : 0.0;
  const auto bake_tiles = [&](const std::vector<Tile>& round) -> absl::Status {
    const ParkedCloud* far = coarse ? &*coarse : nullptr;
    const std::string far_digest = far ? coarse_digest : FarFieldDigest(input, "");
    // After each tile, the models whose fine surfels no later tile needs leave the cache, and
    // those the next tile does not need wait in its file (SurfelCache).
    std::vector<std::vector<size_t>> release(round.size()), to_file(round.size());
    {
      std::vector<size_t> next(count, round.size());  // the next tile to need each model
      for (size_t t = round.size(); t-- > 0;) {
        for (const size_t m : round[t].nearby) {
          if (next[m] == round.size()) {
            release[t].push_back(m);
          } else if (next[m] > t + 1) {
            to_file[t].push_back(m);
          }
          next[m] = t;
        }
      }
    }
    SurfelCache cache;
    const size_t first_record = out.tiles.size();
    for (size_t t = 0; t < round.size(); ++t) {
      const Tile& tile = round[t];
      const TileDigests digests = DigestTile(input, bounds, tile, plan.tile_size, plan.margin,
                                             plan.sun_cache_bytes, far_digest);
      out.tiles.push_back({tile.cell, {}, digests.near, digests.inputs});
      if (progress && scoped) {
        progress(
            {"tile", static_cast<double>(baked) / static_cast<double>(to_bake),
             absl::StrCat("tile ", tiles_done + 1, " of ", tiles_total, " (cell ", tile.cell.x, ",",
                          tile.cell.y, "): ", tile.owned.size(), " models, ", tile.nearby.size(),
                          " within its margin; inputs ", digests.inputs.substr(0, 12))});
      }
      std::optional<IndirectLight> light;
      if (indirect) {
        TileScope scope{tile.nearby, far, &cache, release[t], to_file[t], tile.owned, plan.tiled};
        // Incremental: surfels far enough from the edits keep their earlier light.
        TileScope::Keep keep{{}, {}, nullptr, bounce, {}, input.settings.reuse_threshold};
        ChangeBound edits;
        if (reuse) {
          std::set<std::string> here;
          for (const size_t m : tile.owned) {
            const std::string& id = models[m]->id;
            auto it = base->record.models.find(id);
            if (base->changes.models.count(id)) here.insert(id);
            if (it == base->record.models.end()) continue;
            if (base->changes.models.count(id)) {
              keep.edited[m] = &it->second;
            } else {
              keep.earlier[m] = &it->second;
              keep.reference[m] = std::max(it->second.mean_irradiance, floor);
            }
          }
          edits = EditSources(*base, now, here);
          keep.edits = &edits;
          scope.keep = &keep;
        }
        ASSIGN_OR_RETURN(light,
                         IndirectLight::Compute(ctx, passes.gbuffer, passes.direct, passes.textures,
                                                input, shadows, sizes, progress, sun_masks,
                                                scoped ? &scope : nullptr, &recorded));
      }
      for (const size_t index : tile.owned) {
        const Model& model = *models[index];
        {
          ASSIGN_OR_RETURN(const std::shared_ptr<const MeshData> mesh, MeshOf(input, model));
          for (BakeWarning& w : CheckLightmapUvs(model, *mesh)) {
            out.warnings.push_back(std::move(w));
          }
        }
        ReturnFreeHeapIfGrown(plan.tiled);
        rank[index] = static_cast<int64_t>(out.tiles.size());
        // Progress counts models in the order they are baked (tile by tile).
        const Reporter report{progress, baked++, std::max<size_t>(to_bake, 1), model.id};
        ASSIGN_OR_RETURN(
            Lightmap baked_map,
            BakeModel(ctx, passes, input, shadows, suns, model, static_cast<int32_t>(index),
                      sizes[index], report, &out.warnings, light ? &*light : nullptr));
        RecordedModel& entry = now.models[model.id];
        if (auto it = recorded.find(index); it != recorded.end()) {  // its surfels
          entry = std::move(it->second);
          recorded.erase(it);
        }
        entry.bounds = bounds[index];
        entry.mean_irradiance = MeanIrradiance(baked_map);
        if (spill) {
          RETURN_IF_ERROR(spill->Put(index, baked_map));
        } else {
          lightmaps.insert_or_assign(index, std::move(baked_map));
        }
        // Its kept surfels' light is as old as their drift says.
        entry.reuse_bound = 0;
        for (const float d : entry.drift)
          entry.reuse_bound = std::max<double>(entry.reuse_bound, d);
        // An incremental bake's later rounds read the entries of the models baked so far.
        if (spill && !reuse) {
          auto node = now.models.extract(model.id);
          RETURN_IF_ERROR(spill->PutRecord(index, model.id, std::move(node.mapped())));
        }
      }
      if (scoped) ++tiles_done;
      ReturnFreeHeap(plan.tiled);
    }
    // The records' model ids once the round is baked: made as each tile began, these copies of
    // every owned model's id (0.15 MiB at 1 km²) stood under every later tile's peak.
    for (size_t t = 0; t < round.size(); ++t) {
      std::vector<std::string>& owned = out.tiles[first_record + t].owned;
      owned.reserve(round[t].owned.size());
      for (const size_t m : round[t].owned) owned.push_back(models[m]->id);
    }
    recorded.clear();  // the surfels of nearby models no tile here owned
    return absl::OkStatus();
  };
  // Reused models' bounds, accumulated (IndirectChangeBound, one per model); a bake that reuses
  // nothing leaves it empty (32 B a model held through the tiles).
  std::vector<Drift> drift;
  if (reuse) {
    // Round 1 sees the world through the earlier surfels of the models no edit touched.
    std::vector<bool> fresh(count, false);
    RETURN_IF_ERROR(
        park(FarFieldFromRecord(input.scene, base->record, now, fresh, base->changes.models)));
    RETURN_IF_ERROR(bake_tiles(tiles));
    // Round 2: the models whose indirect-change bound exceeds the threshold.
    drift = IndirectChangeBound(input.scene, bounds, *base, *reuse, now,
                                input.settings.reuse_threshold);
    std::vector<bool> round2(count, false);
    for (size_t i = 0; i < count; ++i) {
      round2[i] = !reuse->rebake[i] && drift[i].bound > input.settings.reuse_threshold;
    }
    if (std::count(round2.begin(), round2.end(), true) > 0) {
      const std::vector<Tile> more = TilesToRebake(plan, round2);
      tiles_total += static_cast<int>(more.size());
      for (const Tile& tile : more) to_bake += tile.owned.size();
      if (progress) {
        progress({"plan", static_cast<double>(baked) / static_cast<double>(to_bake),
                  absl::StrCat(std::count(round2.begin(), round2.end(), true),
                               " more models over the indirect-change threshold of ",
                               input.settings.reuse_threshold)});
      }
      for (SunShadowMap& sun : suns) {
        RETURN_IF_ERROR(
            passes.sun.RenderRegions(ctx, passes.shadow, casters, sun, bounds_of(round2)));
      }
      for (size_t i = 0; i < count; ++i) fresh[i] = reuse->rebake[i];
      RETURN_IF_ERROR(park(FarFieldFromRecord(input.scene, base->record, now, fresh, {})));
      RETURN_IF_ERROR(bake_tiles(more));
      for (size_t i = 0; i < count; ++i) reuse->rebake[i] = reuse->rebake[i] || round2[i];
    }
  } else {
    RETURN_IF_ERROR(bake_tiles(tiles));
  }
  // A warm device's next bake takes the maps whose light and casters it shares (shadow_maps.h).
  out.plan.shadow_renders = shadows.renders();
  out.plan.shadow_peak_bytes = shadows.peak_bytes();
  if (device) {
    passes.shadow.Keep(std::move(shadows).Release());
    passes.sun.Keep(suns);
  } else {
    shadows.Evict();
  }
  // The seams read only the lightmaps: what lit them leaves first (what a warm device keeps is
  // its own). At 1 km² the pool's 32 MiB were held through the seams, whose peak matched the
  // tiles'.
  suns.clear();
  coarse.reset();
  ReturnFreeHeap(plan.tiled);
  for (const std::string& id : unshadowed) {
    out.warnings.push_back({id, absl::StrCat("light is baked unshadowed: the shadow maps of "
                                             "the bake exceed the budget of ",
                                             kShadowTexelBudget, " texels")});
  }
  // Seams (server/bake/seams.h) on the final lightmaps of all models; an incremental bake keeps
  // its reused lightmaps as they are and moves only the re-baked side of a seam. One component
  // of seams at a time in tile order, each lightmap read just before its first and handed on
  // just after its last (StitchSeamsInOrder): a world's lightmaps are not held together.
  // Its own stage, so that progress (and bench_tiles' stage times) do not put it under the
  // last model's readback: 10 s of the 1 km² city's 200.
  if (progress) {
    progress({"seams", 1.0, absl::StrCat("seams and records of ", count, " models")});
  }
  // Reused models (an incremental bake's) are read only as seam neighbours: the base's.
  std::vector<bool> fixed(count, false);
  for (size_t i = 0; i < count; ++i) {
    fixed[i] = !(spill && spill->Has(i)) && lightmaps.find(i) == lightmaps.end();
  }
  const auto load = [&](size_t i) -> absl::StatusOr<Lightmap> {
    if (fixed[i]) return base->lightmap(models[i]->id);
    if (spill && spill->Has(i)) return spill->Get(i);
    return std::move(lightmaps.extract(i).mapped());
  };
  // A baked model's lightmap once it is final: to the sink, else into the output's slot.
  std::vector<Lightmap> slots(input.lightmap_sink ? 0 : count);
  std::vector<bool> emitted(count, false);
  std::vector<double> mean_irradiance(count, 0.0);
  size_t rebaked = 0;
  const auto emit = [&](size_t i, Lightmap lm) -> absl::Status {
    if (fixed[i]) return absl::OkStatus();  // a reused neighbour: its bytes stay the base's
    emitted[i] = true;
    ++rebaked;
    mean_irradiance[i] = MeanIrradiance(lm);  // after stitching
    out.texels += static_cast<int64_t>(lm.width) * lm.height;
    if (input.lightmap_sink) return input.lightmap_sink(std::move(lm));
    slots[i] = std::move(lm);
    return absl::OkStatus();
  };
  if (input.settings.stitch_seams) {
    ASSIGN_OR_RETURN(std::vector<SeamEdge> seams, FindSeams(input));
    std::erase_if(seams, [&](const SeamEdge& e) { return fixed[e.a.model] && fixed[e.b.model]; });
    std::vector<glm::ivec2> sides(count);
    for (size_t i = 0; i < count; ++i) sides[i] = glm::ivec2(sizes[i]);
    SeamsHeld held;
    RETURN_IF_ERROR(
        StitchSeamsInOrder(seams, sides, rank, reuse ? &fixed : nullptr, {load, emit}, &held));
    out.plan.seam_held_lightmaps = static_cast<int64_t>(held.lightmaps);
    out.plan.seam_held_bytes = held.bytes;
  }
  for (size_t i = 0; i < count; ++i) {  // the models no seam touches, from the spill one by one
    if (fixed[i] || emitted[i]) continue;
    ASSIGN_OR_RETURN(Lightmap lm, load(i));
    RETURN_IF_ERROR(emit(i, std::move(lm)));
  }
  // The record, entry by entry in scene order: to the sink (a tiled bake's entries come from
  // the spill one at a time), else into the output.
  const auto record = [&](const std::string& id, RecordedModel entry) -> absl::Status {
    if (input.record_sink) return input.record_sink(id, std::move(entry));
    out.record.models.emplace(id, std::move(entry));
    return absl::OkStatus();
  };
  for (size_t i = 0; i < count; ++i) {
    const std::string& id = models[i]->id;
    if (fixed[i]) {  // reused: the earlier record entry, its bound accumulated
      RecordedModel entry = base->record.models.at(id);
      if (entry.baked_in.empty()) entry.baked_in = base->revision;
      CHECK(i < drift.size());  // only an incremental bake reuses
      entry.reuse_bound = drift[i].bound;
      entry.drift = std::move(drift[i].surfels);
      out.reused.push_back({id, entry.baked_in, entry.reuse_bound});
      RETURN_IF_ERROR(record(id, std::move(entry)));
      continue;
    }
    RecordedModel entry;
    if (spill && spill->HasRecord(i)) {
      ASSIGN_OR_RETURN(entry, spill->GetRecord(i));
    } else {
      entry = std::move(now.models.extract(id).mapped());
    }
    entry.mean_irradiance = mean_irradiance[i];
    RETURN_IF_ERROR(record(id, std::move(entry)));
    if (!input.lightmap_sink) out.lightmaps.push_back(std::move(slots[i]));
  }
  if (reuse) out.base_revision = base->revision;
  if (progress) {
    progress(
        {"done", 1.0,
         absl::StrCat(rebaked, " lightmaps",
                      out.reused.empty() ? "" : absl::StrCat(", ", out.reused.size(), " reused"))});
  }
  return out;
}

}  // namespace cloudgi
