// Indirect light: surfels (surfels.cc) from a G-buffer + direct pass per model, bounces through
// the octree gather (server/bake/octree/), K-nearest interpolation on a CPU grid, and a small
// compute pass adding E_indirect/π to the lightmap samples. Everything runs in a fixed order:
// bakes stay bit-identical.
#include "server/bake/indirect.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <unordered_map>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "server/bake/far_field.h"
#include "server/bake/free_heap.h"
#include "server/bake/indirect_solve.h"
#include "server/bake/parked_cloud.h"
#include "server/bake/surfel_set.h"

namespace cloudgi {

bool NeedsIndirect(const BakeInput& input) {
  const glm::vec3 sky = input.scene.environment.sky_radiance;
  return input.settings.bounces > 0 || sky.r > 0 || sky.g > 0 || sky.b > 0;
}

namespace {

// The surfels of a tile whose light the tile's own models interpolate: those of its owned
// models, and the surfels of other models that an owned texel's K-nearest query can take
// (IndirectLight::Interpolate): within kFinalReach surfel spacings of an owned surfel and
// near its plane (kFinalPlane spacings, ten times the query's own tolerance, for curved
// surfaces), facing its side. A texel takes another model's surfel only when it lies in the
// texel's tangent plane (coplanar models that touch blend across their border), so a street's
// texels never read the walls along it. The rest of the margin is only lit to light these: its
// last gather would be wasted, and it is most of the tile's receivers.
constexpr float kFinalReach = 4.0f;
constexpr float kFinalPlane = 0.5f;
std::vector<bool> FinalReceivers(const SurfelSet& set, const TileScope& tile) {
  std::vector<bool> final(set.surfels.size(), false);
  if (set.surfels.empty()) return final;
  double area = 0;
  for (const Surfel& s : set.surfels) area += s.area;
  const float spacing =
      static_cast<float>(std::sqrt(area / static_cast<double>(set.surfels.size())));
  const float reach = kFinalReach * spacing, plane = kFinalPlane * spacing;
  std::vector<bool> owned(
      static_cast<size_t>(*std::max_element(set.models.begin(), set.models.end()) + 1), false);
  for (const size_t m : tile.owned) {
    if (m < owned.size()) owned[m] = true;
  }
  // The owned surfels in cells of side `reach`: one within reach lies in a neighbouring cell.
  const auto cell_of = [reach](const glm::vec3& p) { return glm::ivec3(glm::floor(p / reach)); };
  const auto key = [](const glm::ivec3& c) {
    return (static_cast<uint64_t>(static_cast<uint32_t>(c.x) & 0x1FFFFF) << 42) |
           (static_cast<uint64_t>(static_cast<uint32_t>(c.y) & 0x1FFFFF) << 21) |
           static_cast<uint64_t>(static_cast<uint32_t>(c.z) & 0x1FFFFF);
  };
  std::unordered_map<uint64_t, std::vector<uint32_t>> cells;
  for (size_t i = 0; i < set.surfels.size(); ++i) {
    final[i] = owned[static_cast<size_t>(set.models[i])];
    if (final[i]) cells[key(cell_of(set.surfels[i].position))].push_back(static_cast<uint32_t>(i));
  }
  const auto read_by = [&](const Surfel& other, const Surfel& mine) {
    const glm::vec3 d = other.position - mine.position;
    return glm::dot(d, d) <= reach * reach && std::abs(glm::dot(mine.normal, d)) <= plane &&
           glm::dot(mine.normal, other.normal) > 0.0f;
  };
  for (size_t i = 0; i < set.surfels.size(); ++i) {
    if (final[i]) continue;
    const glm::ivec3 c = cell_of(set.surfels[i].position);
    for (int dx = -1; dx <= 1 && !final[i]; ++dx) {
      for (int dy = -1; dy <= 1 && !final[i]; ++dy) {
        for (int dz = -1; dz <= 1 && !final[i]; ++dz) {
          const auto it = cells.find(key(c + glm::ivec3(dx, dy, dz)));
          if (it == cells.end()) continue;
          for (const uint32_t j : it->second) {
            if (read_by(set.surfels[i], set.surfels[j])) {
              final[i] = true;
              break;
            }
          }
        }
      }
    }
  }
  return final;
}

// The surfels an incremental tile keeps (TileScope::Keep): their recorded light, with the
// per-bounce radiosity moved by the change of their own B₀.
struct KeptSurfels {
  std::vector<Surfel> surfels;
  std::vector<int32_t> models;
  PerBounce radiosity;  // [bounce − 1][kept]
  std::vector<glm::vec3> indirect;
  std::vector<uint8_t> hidden;
  std::vector<float> drift;
};

// Splits `set` into the surfels to gather again (left in `set`) and the kept ones; `slot[i]`
// (i = the surfel's index before the split) is its index in `set` (>= 0) or −1 − its index in
// the kept ones. A surfel is kept when its recorded drift plus the edits' bound at it (their
// surfel changes, and the B₀ changes of this tile's unedited surfels other than its own) stays
// within the threshold of its model's reference irradiance.
KeptSurfels SplitKept(SurfelSet& set, const BakeInput& input, const TileScope::Keep& keep,
                      std::vector<int64_t>* slot) {
  const size_t n = set.surfels.size();
  const bool lit = input.settings.bounces > 0;
  std::map<int32_t, size_t> count;  // surfels per model
  for (const int32_t m : set.models) ++count[m];
  // Per surfel: its model's earlier record and its index there, when the model pairs up (the
  // same number of surfels: the same raster); `edited`: the model was edited (never kept).
  std::vector<const RecordedModel*> rec(n, nullptr);
  std::vector<size_t> local(n, 0);
  std::vector<bool> edited(n, false);
  for (size_t i = 0, j = 0; i < n; ++i) {
    j = i > 0 && set.models[i] == set.models[i - 1] ? j + 1 : 0;
    const size_t m = static_cast<size_t>(set.models[i]);
    auto it = keep.earlier.find(m);
    edited[i] = it == keep.earlier.end();
    const RecordedModel* r = nullptr;
    if (!edited[i]) {
      r = it->second;
    } else if (auto e = keep.edited.find(m); e != keep.edited.end()) {
      r = e->second;
    }
    if (r && !r->radiosity.empty() && r->surfels.size() == count[set.models[i]]) {
      rec[i] = r, local[i] = j;
    }
  }
  const auto b0 = [&](size_t i) {
    const Surfel& x = set.surfels[i];
    return x.emission + (lit ? x.albedo * set.direct[i] : glm::vec3(0.0f));
  };
  // The changes: the other tiles' and edits', and here each surfel's from its earlier self. An
  // unedited surfel changed its B₀ (a moved shadow); an edited one moved, its B until gathered
  // estimated as its new B₀ plus its old B − B₀. Edited surfels that do not pair count alone.
  ChangeBound bound = *keep.edits;
  std::vector<size_t> own(n, SIZE_MAX);  // the index of each surfel's own change in `bound`
  for (size_t i = 0; i < n; ++i) {
    const Surfel& x = set.surfels[i];
    if (!rec[i]) {
      if (edited[i])
        bound.Add(x.position, x.normal, glm::vec3(0.0f), x.position, x.normal, x.area * b0(i));
      continue;
    }
    const RecordedModel& r = *rec[i];
    const size_t j = local[i];
    const std::vector<glm::vec3>& old = edited[i] ? r.radiosity.back() : r.radiosity[0];
    const glm::vec3 now = edited[i] ? b0(i) + r.radiosity.back()[j] - r.radiosity[0][j] : b0(i);
    const glm::vec3 phi0 = r.hidden[j] ? glm::vec3(0.0f) : r.surfels[j].area * old[j];
    const glm::vec3 phi1 = r.hidden[j] ? glm::vec3(0.0f) : x.area * glm::max(now, glm::vec3(0.0f));
    own[i] =
        bound.Add(r.surfels[j].position, r.surfels[j].normal, phi0, x.position, x.normal, phi1);
  }
  KeptSurfels kept;
  kept.radiosity.resize(rec.empty() ? 0 : std::max<size_t>(1, input.settings.bounces));
  SurfelSet live;
  slot->assign(n, 0);
  for (size_t i = 0; i < n; ++i) {
    float drift = INFINITY;
    if (rec[i] && !edited[i]) {
      const RecordedModel& r = *rec[i];
      const size_t j = local[i];
      const double ref = keep.reference.at(static_cast<size_t>(set.models[i]));
      drift = r.drift[j] +
              static_cast<float>(keep.bounce *
                                 bound.AtPoint(r.surfels[j].position, r.surfels[j].normal, own[i]) /
                                 ref);
    }
    if (!(drift <= keep.threshold)) {
      (*slot)[i] = static_cast<int64_t>(live.surfels.size());
      live.surfels.push_back(set.surfels[i]);
      live.direct.push_back(set.direct[i]);
      live.coarse.push_back(set.coarse[i]);
      live.models.push_back(set.models[i]);
      continue;
    }
    const RecordedModel& r = *rec[i];
    const size_t j = local[i];
    (*slot)[i] = -1 - static_cast<int64_t>(kept.surfels.size());
    kept.surfels.push_back(set.surfels[i]);
    kept.models.push_back(set.models[i]);
    const glm::vec3 moved = b0(i) - r.radiosity[0][j];
    for (size_t k = 0; k < kept.radiosity.size(); ++k) {
      kept.radiosity[k].push_back(
          glm::max(r.radiosity[std::min(k, r.radiosity.size() - 1)][j] + moved, glm::vec3(0.0f)));
    }
    kept.indirect.push_back(r.indirect[j]);
    kept.hidden.push_back(r.hidden[j]);
    kept.drift.push_back(drift);
  }
  set = std::move(live);
  return kept;
}

}  // namespace

absl::StatusOr<IndirectLight> IndirectLight::Compute(
    const gpu::Context& ctx, const GBufferPass& gbuffer_pass, const DirectLightPass& direct_pass,
    TextureCache& textures, const BakeInput& input, ShadowMapCache& shadows,
    const std::vector<int>& lightmap_sizes, const BakeProgressFn& progress,
    const SunMaskFn& sun_masks, const TileScope* tile, std::map<size_t, RecordedModel>* recorded) {
  const SurfelPasses passes{gbuffer_pass, direct_pass, textures, shadows, sun_masks};
  ASSIGN_OR_RETURN(SurfelSet set, MakeSurfelSet(ctx, passes, input, lightmap_sizes,
                                                tile ? tile->nearby : std::vector<size_t>(), 1.0f,
                                                tile ? tile->cache : nullptr));
  if (tile && tile->cache) RETURN_IF_ERROR(tile->cache->Settle(tile->release, tile->spill));
  // Incremental: the surfels far enough from the edits keep their recorded light.
  std::vector<int64_t> slot;  // before the split: index into `set` (>= 0) or −1 − kept index
  KeptSurfels kept;
  if (tile && tile->keep) {
    kept = SplitKept(set, input, *tile->keep, &slot);
    if (progress) {
      progress({"gather", 0.0,
                absl::StrCat(set.surfels.size(), " surfels gathered again, ", kept.surfels.size(),
                             " keep their earlier light")});
    }
  } else {
    slot.resize(set.surfels.size());
    for (size_t i = 0; i < slot.size(); ++i) slot[i] = static_cast<int64_t>(i);
  }
  if (tile) set.final = FinalReceivers(set, *tile);
  // A tile sees the world beyond its margin through the coarse cloud's surfels of the models
  // it does not hold, merged into clusters that grow with the distance (far_field.h); the kept
  // surfels of its own models join them as they are.
  FarField far;
  if (tile && !set.surfels.empty()) {
    std::vector<bool> near(input.scene.models.size(), false);
    for (const size_t m : tile->nearby) near[m] = true;
    ASSIGN_OR_RETURN(const ParkedCloud::Mapped coarse, tile->coarse->Map());
    far = MergeFarField(coarse.view, near, SurfelBounds(set.surfels),
                        input.settings.far_cluster_ratio);
    far.radiosity.resize(std::max(far.radiosity.size(), kept.radiosity.size()));
    for (size_t i = 0; i < kept.surfels.size(); ++i) {
      if (kept.hidden[i]) continue;
      far.surfels.push_back(kept.surfels[i]);
      for (size_t k = 0; k < kept.radiosity.size(); ++k) {
        far.radiosity[k].push_back(kept.radiosity[k][i]);
      }
    }
  }
  std::vector<bool> inside;
  PerBounce seen;
  ASSIGN_OR_RETURN(std::vector<glm::vec3> e_in,
                   SolveBounces(ctx, set, input, progress, tile && tile->tiled, &inside,
                                tile ? &far.surfels : nullptr, tile ? &far.radiosity : nullptr,
                                recorded ? &seen : nullptr));
  if (recorded) {  // in raster order, gathered and kept surfels alike
    std::set<size_t> owned;
    if (tile) owned.insert(tile->owned.begin(), tile->owned.end());
    for (const int64_t at : slot) {
      const bool again = at >= 0;
      const size_t i = again ? static_cast<size_t>(at) : static_cast<size_t>(-1 - at);
      const size_t m = static_cast<size_t>(again ? set.models[i] : kept.models[i]);
      if (tile && !owned.count(m)) continue;
      RecordedModel& rec = (*recorded)[m];
      rec.surfels.push_back(again ? set.surfels[i] : kept.surfels[i]);
      rec.hidden.push_back(again ? (inside[i] ? 1 : 0) : kept.hidden[i]);
      const PerBounce& b = again ? seen : kept.radiosity;
      rec.radiosity.resize(b.size());
      for (size_t k = 0; k < b.size(); ++k) rec.radiosity[k].push_back(b[k][i]);
      rec.indirect.push_back(again ? e_in[i] : kept.indirect[i]);
      rec.drift.push_back(again ? 0.0f : kept.drift[i]);
    }
  }
  if (!set.final.empty()) {  // only the final receivers have the last bounce's light
    size_t n = 0;
    for (size_t i = 0; i < set.surfels.size(); ++i) {
      if (!set.final[i]) continue;
      set.surfels[n] = set.surfels[i], e_in[n] = e_in[i], set.models[n] = set.models[i];
      inside[n++] = inside[i];
    }
    set.surfels.resize(n), e_in.resize(n), set.models.resize(n), inside.resize(n);
  }
  for (size_t i = 0; i < kept.surfels.size(); ++i) {  // kept surfels interpolate their old E
    set.surfels.push_back(kept.surfels[i]);
    e_in.push_back(kept.indirect[i]);
    set.models.push_back(kept.models[i]);
    inside.push_back(kept.hidden[i] != 0);
  }
  if (progress) progress({"interpolate", 0.0, "indirect light: K-nearest grid"});
  ASSIGN_OR_RETURN(IndirectLight light, FromSurfels(ctx, std::move(set.surfels), std::move(e_in),
                                                    std::move(set.models)));
  light.inside_ = std::move(inside);
  return light;
}

absl::StatusOr<CoarseCloud> IndirectLight::ComputeCoarse(
    const gpu::Context& ctx, const GBufferPass& gbuffer_pass, const DirectLightPass& direct_pass,
    TextureCache& textures, const BakeInput& input, const std::vector<Tile>& tiles,
    ShadowMapCache& shadows, const std::vector<int>& lightmap_sizes, const BakeProgressFn& progress,
    const SunMaskFn& sun_masks) {
  SurfelSet set;
  const SurfelPasses passes{gbuffer_pass, direct_pass, textures, shadows, sun_masks};
  SolveParts parts;
  parts.model_count = input.scene.models.size();
  parts.ratio = input.settings.far_cluster_ratio;
  std::vector<size_t> tile_begin;  // each tile's first surfel in the set
  std::vector<int64_t> counts;
  for (const Tile& tile : tiles) {
    ASSIGN_OR_RETURN(const SurfelSet made, MakeSurfelSet(ctx, passes, input, lightmap_sizes,
                                                         tile.owned, kCoarseCloudScale));
    tile_begin.push_back(set.surfels.size());
    counts.push_back(static_cast<int64_t>(made.surfels.size()));
    set.Append(made);
    // Each tile's rasters, masks and lamp renders leave freed heap behind that glibc keeps
    // resident, and the cloud's own growth fragments it: untrimmed, the 1 km² city's RSS rose
    // 14 MiB over its 64 tiles here (1.6 of it the cloud) and peaked at 163 MiB; trimmed, 150.
    ReturnFreeHeap(true);  // a coarse cloud is made in tiled bakes only
  }
  tile_begin.push_back(set.surfels.size());
  for (TileRun& run : TileRuns(tiles, counts, kCoarsePartSurfels)) {
    parts.parts.push_back({tile_begin[run.first], tile_begin[run.end], std::move(run.nearby)});
  }
  // The bounces read no shadow map, and the maps' freed pages would stay resident under the
  // solve (the 1 km² city: 183 MiB at its start, 119 with them returned).
  shadows.Evict();
  ReturnFreeHeap(true);  // a coarse cloud is made in tiled bakes only
  std::vector<bool> inside;
  PerBounce seen;
  RETURN_IF_ERROR(
      SolveBounces(ctx, set, input, progress, true, &inside, nullptr, nullptr, &seen, &parts)
          .status());
  // Sized exactly: the cloud is held through every tile, and vectors grown by push_back kept
  // up to twice its bytes (the 1 km² city: 2.5 MiB of heap for a 1.6 MiB cloud).
  const size_t kept = static_cast<size_t>(std::count(inside.begin(), inside.end(), false));
  CoarseCloud cloud;
  cloud.surfels.reserve(kept);
  cloud.models.reserve(kept);
  cloud.radiosity.resize(seen.size());
  for (std::vector<glm::vec3>& b : cloud.radiosity) b.reserve(kept);
  for (size_t i = 0; i < set.surfels.size(); ++i) {
    if (inside[i]) continue;  // seen by nobody
    cloud.surfels.push_back(set.surfels[i]);
    cloud.models.push_back(set.models[i]);
    for (size_t k = 0; k < seen.size(); ++k) cloud.radiosity[k].push_back(seen[k][i]);
  }
  return cloud;
}

CoarseView CoarseCloud::View() const {
  CoarseView v{surfels, models, {}};
  for (const std::vector<glm::vec3>& b : radiosity) v.radiosity.emplace_back(b);
  return v;
}

std::string CoarseCloud::RawBytes() const {
  std::string out;
  auto append = [&](const auto& v) {
    out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(v[0]));
  };
  append(surfels);
  append(models);
  for (const std::vector<glm::vec3>& b : radiosity) append(b);
  return out;
}

absl::StatusOr<IndirectLight> IndirectLight::FromSurfels(const gpu::Context& ctx,
                                                         std::vector<Surfel> surfels,
                                                         std::vector<glm::vec3> indirect,
                                                         std::vector<int32_t> models) {
  if (surfels.size() != indirect.size()) {
    return absl::InvalidArgumentError(absl::StrCat("indirect light: ", surfels.size(),
                                                   " surfels but ", indirect.size(),
                                                   " irradiance values"));
  }
  if (!models.empty() && models.size() != surfels.size()) {
    return absl::InvalidArgumentError(absl::StrCat("indirect light: ", surfels.size(),
                                                   " surfels but ", models.size(), " model ids"));
  }
  IndirectLight light;
  light.models_ = std::move(models);
  light.surfels_ = std::move(surfels);
  light.indirect_ = std::move(indirect);
  light.BuildGrid();
  RETURN_IF_ERROR(light.CreatePipeline(ctx));
  return light;
}

}  // namespace cloudgi
