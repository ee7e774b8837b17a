// The bounces of a surfel set (indirect_solve.h): one octree and one gather per bounce, or per
// bounce and part. Everything runs in a fixed order: bakes stay bit-identical.
#include "server/bake/indirect_solve.h"

#include <algorithm>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "server/bake/free_heap.h"
#include "server/bake/octree/gather.h"
#include "server/bake/octree/octree.h"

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
// Beyond kFarAggregateDistance the cut weighs a node's solid angle by its cosine to the
// receiver's normal, by no less than this (GatherOptions::min_cosine): a node low over the
// horizon may subtend up to 4× the limit, as wide as the 16² micro-buffer's outer cells. In a
// city those are most of the far field's nodes: the 1 km² city's cuts fell from 991 disks per
// receiver to 574, the 245 m city's from 564 to 366, with the error against brute-force Monte
// Carlo unchanged (docs/tiles.md). Nearer than 32 m the cut is as before, so a scene smaller
// than that (the Cornell box) bakes as before.
constexpr float kBakeMinCosine = 0.25f;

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

// One gather: the octree over `sources` (reordered like the tree, which the gather reads in
// place), then E and the back fraction at `receivers`. `what` names the bounce (and part) in
// the "octree" and "gather" progress events, by which benchmarks time the stages.
absl::StatusOr<std::vector<glm::vec3>> GatherFrom(
    const gpu::Context& ctx, std::vector<Surfel>& sources, const Bounds& bounds,
    const std::vector<Receiver>& receivers, const GatherOptions& options, bool tiled,
    const BakeProgressFn& progress, const std::string& what, std::vector<float>* back) {
  if (progress) progress({"octree", 0.0, absl::StrCat(what, ": ", sources.size(), " surfels")});
  // What no receiver's cut reaches goes before the gather, most of a tile's far field: below
  // the cells that bound it, never held by the build; the rest, and the surfels, then.
  GatherOptions cut = options;
  // The build's buffers (its surfels, levels and window nodes, each a block of its own) fit
  // none of the holes that the surfel rasters and the far field's merge left in the heap, which
  // glibc keeps resident. Given back first, the 1 km² city's `octree` stage peaked at 146.8 and
  // 147.9 MiB against 148.4 and 148.6 (interleaved child runs); the small city, whose peak is
  // its models' direct light, stayed at 142.6–142.9 MiB against 142.7–143.0.
  ReturnFreeHeap(tiled);
  ASSIGN_OR_RETURN(Octree tree, BuildOctree(ctx, sources, bounds,
                                            SealCellsForReceivers(sources, receivers, &cut)));
  SortSurfelsLikeTree(&tree, &sources);
  const PruneStats pruned = PruneForReceivers(&tree, &sources, receivers, &cut);
  if (progress) {
    progress({"gather", 0.0,
              absl::StrCat(what, ": ", receivers.size(), " receivers, ", pruned.nodes_after, " of ",
                           pruned.nodes_before, " nodes, ", pruned.surfels_after, " of ",
                           pruned.surfels_before, " surfels")});
  }
  // The gather is a tile's peak, and it stacked on the heap that the surfel rasters, the far
  // field and the octree build had freed: pages glibc keeps resident, more of them the larger
  // the tile's far field (the 1 km² city: 8 MiB, the 0.06 km² city: 4; docs/tiles.md).
  ReturnFreeHeap(tiled);
  return GatherIrradiance(ctx, tree, sources, receivers, cut, back);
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
  const std::vector<absl::Span<const glm::vec3>> per_bounce = {b};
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

}  // namespace

absl::StatusOr<std::vector<glm::vec3>> SolveBounces(
    const gpu::Context& ctx, SurfelSet& set, const BakeInput& input, const BakeProgressFn& progress,
    bool tiled, std::vector<bool>* inside, std::vector<Surfel>* fixed, PerBounce* fixed_radiosity,
    PerBounce* seen, const SolveParts* parts) {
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
  options.min_cosine = kBakeMinCosine;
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
      // Not twice that (the gather's pruning gives the capacity back each bounce).
      sources.reserve(surfels.size() + (fixed ? fixed->size() : 0));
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

}  // namespace cloudgi
