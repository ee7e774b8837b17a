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
#include "server/bake/octree/gather.h"
#include "server/bake/octree/octree.h"
#include "server/bake/surfel_set.h"

namespace cloudgi {
namespace {

// A surfel whose gather sees the backs of surfels in more than this fraction of its cells is
// inside closed geometry: left out of the interpolation (it would darken its neighbours).
constexpr float kInsideBackFraction = 0.5f;
// The bake's gather cut (sr; GatherOptions' own default is 0.03). Measured on the Cornell box
// against the path-traced reference (indirect_reference_test) and on bench/indirect at 24,820
// receivers: 0.03 sr gave 9.74 % RMSE and 16.3 s per bounce, 0.06 sr 8.7 % and 9.8 s, 0.1 sr
// 7.4 % and 6.8 s, the furnace staying within 1 % of the series throughout. Finer cuts read
// 4-9 % low there: a few small, very bright surfels (the ceiling under the bulb) drawn as
// single disks are hit or missed by the 16² cell rays, where an aggregate spreads their power
// over a disk the cells sample well.
constexpr float kBakeMaxSolidAngle = 0.1f;
// m: from here on a mixed-normal node within the cut's solid angle is one disk whichever way it
// faces (GatherOptions::far_distance). Nearer, it must be seen from outside a closed surface:
// from inside a room its disk's rim lets through what the walls hide. Beyond a room's size that
// no longer holds, and in a city the nodes mixing ground, walls and roofs failed the closed-surface
// test out to hundreds of metres: the 1 km² city's cuts were 1,630 disks per receiver, 970 with
// this (docs/indirect.md).
constexpr float kFarAggregateDistance = 32.0f;

// E at every surfel from E at the coarse receivers `coarse` (indices into set.surfels, those
// found inside closed geometry left out): their own values, the rest K-nearest interpolated as
// lightmap texels are (same normal and model rules).
absl::StatusOr<std::vector<glm::vec3>> SpreadFromCoarse(const gpu::Context& ctx,
                                                        const SurfelSet& set,
                                                        const std::vector<uint32_t>& coarse,
                                                        const std::vector<glm::vec3>& e_coarse,
                                                        const std::vector<bool>& inside) {
  std::vector<Surfel> from;
  std::vector<glm::vec3> values;
  std::vector<int32_t> models;
  for (size_t j = 0; j < coarse.size(); ++j) {
    if (inside[coarse[j]]) continue;
    from.push_back(set.surfels[coarse[j]]);
    values.push_back(e_coarse[j]);
    models.push_back(set.models[coarse[j]]);
  }
  std::vector<glm::vec3> e(set.surfels.size(), glm::vec3(0.0f));
  if (from.empty()) return e;
  ASSIGN_OR_RETURN(
      const IndirectLight light,
      IndirectLight::FromSurfels(ctx, std::move(from), std::move(values), std::move(models)));
  for (size_t i = 0; i < e.size(); ++i) {
    const Surfel& s = set.surfels[i];
    e[i] = light.Interpolate(s.position, s.normal, set.models[i]);
  }
  for (size_t j = 0; j < coarse.size(); ++j) e[coarse[j]] = e_coarse[j];
  return e;
}

// A tiled bake's coarse solve in parts (issue 5): the receivers of a few neighbouring tiles at
// a time, lit by the coarse surfels of the models within their margins as they are and by the
// rest of the world merged into clusters as a tile's far field is (far_field.h). One tree over
// every coarse surfel grew the solve's memory with the world's area (the 1 km² city's solve
// peaked at 137.6 MiB whole, 134.2 in parts; 118.8 at 0.06 km²).
struct SolvePart {
  size_t begin = 0, end = 0;   // the part's receivers: set.surfels[begin, end)
  std::vector<size_t> nearby;  // scene-order model indices whose surfels are seen as they are
};
struct SolveParts {
  std::vector<SolvePart> parts;
  size_t model_count = 0;  // scene models
  float ratio = kFarClusterRatio;
};

using PerBounce = std::vector<std::vector<glm::vec3>>;

// One gather: the octree over `sources` (reordered like the tree, which the gather reads in
// place), then E and the back fraction at `receivers`. `what` names the bounce (and part) in
// the "octree" and "gather" progress events, by which benchmarks time the stages.
absl::StatusOr<std::vector<glm::vec3>> GatherFrom(
    const gpu::Context& ctx, std::vector<Surfel>& sources, const Bounds& bounds,
    const std::vector<Receiver>& receivers, const GatherOptions& options, bool tiled,
    const BakeProgressFn& progress, const std::string& what, std::vector<float>* back) {
  if (progress) progress({"octree", 0.0, absl::StrCat(what, ": ", sources.size(), " surfels")});
  ASSIGN_OR_RETURN(Octree tree, BuildOctree(ctx, sources, bounds));
  SortSurfelsLikeTree(&tree, &sources);
  if (progress) {
    progress({"gather", 0.0, absl::StrCat(what, ": ", receivers.size(), " receivers")});
  }
  // The gather is a tile's peak, and it stacked on the heap that the surfel rasters, the far
  // field and the octree build had freed: pages glibc keeps resident, more of them the larger
  // the tile's far field (the 1 km² city: 8 MiB, the 0.06 km² city: 4; docs/tiles.md).
  ReturnFreeHeap(tiled);
  return GatherIrradiance(ctx, tree, sources, receivers, options, back);
}

// One bounce of a solve in parts: E (and the back fraction) at `receivers`, the surfels
// `index` (ascending) of `set`, whose radiosity is B_{k−1}; surfels `inside` are not seen.
absl::Status GatherInParts(const gpu::Context& ctx, const SurfelSet& set,
                           const std::vector<bool>& inside, const SolveParts& parts,
                           const std::vector<Receiver>& receivers,
                           const std::vector<uint32_t>& index, const GatherOptions& options,
                           const BakeProgressFn& progress, const std::string& what,
                           std::vector<glm::vec3>* e, std::vector<float>* back) {
  const std::vector<Surfel>& surfels = set.surfels;
  // Each model's surfels are contiguous (the set is made model by model): [first, last).
  std::vector<std::pair<size_t, size_t>> range(parts.model_count, {0, 0});
  for (size_t i = surfels.size(); i-- > 0;) {
    auto& r = range[static_cast<size_t>(set.models[i])];
    if (r.second == 0) r.second = i + 1;
    r.first = i;
  }
  std::vector<glm::vec3> b(surfels.size());
  for (size_t i = 0; i < surfels.size(); ++i) b[i] = surfels[i].radiosity;
  const std::vector<const std::vector<glm::vec3>*> per_bounce = {&b};
  e->assign(receivers.size(), glm::vec3(0.0f));
  back->assign(receivers.size(), 0.0f);
  std::vector<Surfel> sources;
  for (size_t p = 0; p < parts.parts.size(); ++p) {
    const SolvePart& part = parts.parts[p];
    const size_t j0 = static_cast<size_t>(std::lower_bound(index.begin(), index.end(), part.begin) -
                                          index.begin());
    const size_t j1 =
        static_cast<size_t>(std::lower_bound(index.begin(), index.end(), part.end) - index.begin());
    if (j0 == j1) continue;
    std::vector<bool> near(parts.model_count, false);
    sources.clear();
    Bounds near_bounds{surfels[index[j0]].position, surfels[index[j0]].position};
    for (const size_t m : part.nearby) {
      near[m] = true;
      for (size_t i = range[m].first; i < range[m].second; ++i) {
        near_bounds.lo = glm::min(near_bounds.lo, surfels[i].position);
        near_bounds.hi = glm::max(near_bounds.hi, surfels[i].position);
        if (!inside[i]) sources.push_back(surfels[i]);
      }
    }
    FarField far =
        MergeFarField(surfels, set.models, per_bounce, &inside, near, near_bounds, parts.ratio);
    for (size_t i = 0; i < far.surfels.size(); ++i) {
      sources.push_back(far.surfels[i]);
      sources.back().radiosity = far.radiosity[0][i];
    }
    far = FarField();
    const std::vector<Receiver> mine(receivers.begin() + static_cast<ptrdiff_t>(j0),
                                     receivers.begin() + static_cast<ptrdiff_t>(j1));
    std::vector<float> mine_back;
    const Bounds bounds = sources.empty() ? near_bounds : SurfelBounds(sources);
    ASSIGN_OR_RETURN(
        const std::vector<glm::vec3> got,
        GatherFrom(ctx, sources, bounds, mine, options, true, progress,
                   absl::StrCat(what, ", part ", p + 1, " of ", parts.parts.size()), &mine_back));
    std::copy(got.begin(), got.end(), e->begin() + static_cast<ptrdiff_t>(j0));
    std::copy(mine_back.begin(), mine_back.end(), back->begin() + static_cast<ptrdiff_t>(j0));
  }
  return absl::OkStatus();
}

// The bounces (design §4 step 6). B₀ = emission + ρ·E_direct; bounce k gathers E_k from B_{k−1}
// and sets B_k = emission + ρ·(E_direct + E_k), so E_k holds the light that bounced 1..k times
// (and the sky). E_indirect = E_N. bounces = 0 gathers once with B = emission: sky (with its
// occlusion) and emissive surfaces, seen directly.
// Only the last gather runs at every surfel: the earlier ones only feed the next bounce's
// radiosity, which the next gather integrates (smooths) again, so they run at the coarse
// surfels (a quarter) and are interpolated to the rest.
// `inside` receives per surfel whether most of its hemisphere sees the backs of surfels: it
// lies inside closed geometry (the floor under a box), and its light is seen by nobody.
// `fixed` (may be null): surfels that emit but are not gathered at (a tile's view of the world
// beyond its margin), with `fixed_radiosity[k − 1]` their radiosity in bounce k; both are
// emptied once the last gather's sources hold them. `seen` (may be null) receives, per bounce,
// the radiosity that bounce's gather saw of each surfel of `set`. `tiled`: a solve of a tiled
// bake (a tile's or the coarse cloud's), which gives its freed heap back before each gather.
// `parts` (may be null; not with `fixed`): each bounce gathers part by part (SolveParts).
absl::StatusOr<std::vector<glm::vec3>> SolveBounces(
    const gpu::Context& ctx, SurfelSet& set, const BakeInput& input, const BakeProgressFn& progress,
    bool tiled, std::vector<bool>* inside, std::vector<Surfel>* fixed = nullptr,
    PerBounce* fixed_radiosity = nullptr, PerBounce* seen = nullptr,
    const SolveParts* parts = nullptr) {
  std::vector<Surfel>& surfels = set.surfels;
  std::vector<glm::vec3> e_in(surfels.size(), glm::vec3(0.0f));
  if (surfels.empty()) return e_in;
  const Bounds bounds = SurfelBounds(surfels, fixed);
  std::vector<Receiver> all, coarse;
  std::vector<uint32_t> all_index, coarse_index;
  for (uint32_t i = 0; i < surfels.size(); ++i) {
    const Receiver r{surfels[i].position, surfels[i].normal};
    if (set.final.empty() || set.final[i]) all.push_back(r), all_index.push_back(i);
    if (set.coarse[i]) coarse.push_back(r), coarse_index.push_back(i);
  }
  GatherOptions options;
  options.sky_radiance = input.scene.environment.sky_radiance;
  options.max_solid_angle = kBakeMaxSolidAngle;
  options.far_distance = kFarAggregateDistance;
  if (fixed || parts) {  // the cut as the surfels ask for it, not the clusters (gather.h)
    for (const Surfel& sf : surfels) options.pad_area = std::max(options.pad_area, sf.area);
  }
  const int bounces = input.settings.bounces;
  for (size_t i = 0; i < surfels.size(); ++i) {
    surfels[i].radiosity =
        surfels[i].emission + (bounces > 0 ? surfels[i].albedo * set.direct[i] : glm::vec3(0.0f));
  }
  const int gathers = std::max(1, bounces);
  inside->assign(surfels.size(), false);
  std::vector<Surfel> sources;  // the surfels seen: all but those found inside closed geometry
  if (!parts) sources.reserve(surfels.size() + (fixed ? fixed->size() : 0));  // not twice that
  for (int k = 1; k <= gathers; ++k) {
    const bool last = k == gathers;
    if (seen) {
      seen->emplace_back(surfels.size());
      for (size_t i = 0; i < surfels.size(); ++i) seen->back()[i] = surfels[i].radiosity;
    }
    const std::vector<Receiver>& receivers = last ? all : coarse;
    const std::vector<uint32_t>& index = last ? all_index : coarse_index;
    const std::string what = absl::StrCat("bounce ", k, " of ", gathers);
    // A surfel inside closed geometry (the floor under a box) is black, and its disk pokes out
    // past the box's walls as a dark patch on the floor around it: from the next bounce on it
    // is left out of the tree (it hides nothing anyone should see).
    std::vector<float> back;
    std::vector<glm::vec3> e;
    if (parts) {
      RETURN_IF_ERROR(GatherInParts(ctx, set, *inside, *parts, receivers, index, options, progress,
                                    what, &e, &back));
    } else {
      sources.clear();
      for (size_t i = 0; i < surfels.size(); ++i) {
        if (!(*inside)[i]) sources.push_back(surfels[i]);
      }
      if (fixed) {
        const std::vector<glm::vec3>& b = (*fixed_radiosity)[static_cast<size_t>(k - 1)];
        for (size_t i = 0; i < fixed->size(); ++i) {
          sources.push_back((*fixed)[i]);
          sources.back().radiosity = b[i];
        }
      }
      if (last && fixed) {
        // The sources hold the far field now. Its own copy, kept through the last gather (the
        // tile's peak), would cost ~0.9 MiB in an interior tile of the 1 km² city (~12,000 far
        // surfels).
        std::vector<Surfel>().swap(*fixed);
        PerBounce().swap(*fixed_radiosity);
      }
      ASSIGN_OR_RETURN(
          e, GatherFrom(ctx, sources, bounds, receivers, options, tiled, progress, what, &back));
    }
    for (size_t j = 0; j < back.size(); ++j) {
      const size_t i = index[j];
      (*inside)[i] = (*inside)[i] || back[j] > kInsideBackFraction;
    }
    if (last) {  // surfels that are not final receivers keep the previous bounce's E
      for (size_t j = 0; j < e.size(); ++j) e_in[all_index[j]] = e[j];
    } else {
      ASSIGN_OR_RETURN(e_in, SpreadFromCoarse(ctx, set, coarse_index, e, *inside));
    }
    for (size_t i = 0; i < surfels.size(); ++i) {
      surfels[i].radiosity = surfels[i].emission + surfels[i].albedo * (set.direct[i] + e_in[i]);
    }
  }
  return e_in;
}

}  // namespace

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
    far = MergeFarField(*tile->coarse, near, SurfelBounds(set.surfels),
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
