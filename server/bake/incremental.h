// Incremental bakes (issue 6; design §3 and §4 "What a change touches"): a bake of revision
// R+1 that knows the bake of an earlier revision R re-bakes only the lightmaps the edits since R
// can change, and keeps the others byte for byte.
//
// What a bake leaves for the next one is its BakeRecord: per model its world bounds, the mean
// irradiance of its lightmap and its final surfels with the radiosity each bounce saw. The next
// bake decides in two rounds:
//  1. Direct reach (PlanDirectReach): the edited models; models whose bounds + margin meet an
//     edited model's old or new bounds; models in the sun shadow volume of those bounds; models
//     in the shadow cone those bounds cast from a shadowed point or spot light (the design's
//     rule leaves this out, but a moved model changes the shadows it casts from a lamp on
//     anything behind it); models in range of an edited light (its old or new version).
//  2. Indirect reach (IndirectChangeBound): every other model sees the edit only through bounced
//     light. Its irradiance changes by at most ΔE ≤ Σ A·|ΔB| / (π·d²) over the surfels that
//     changed (an edited model's old and new surfels, and the radiosity change of each surfel of
//     the models round 1 re-baked), d = distance from the surfel to the model's bounds. Relative
//     to the model's mean irradiance and added to what earlier reuses of it accumulated, a
//     bound above settings.reuse_threshold re-bakes it too; below, it is reused and the bound
//     recorded. Light bounced twice on the way (through a model round 2 re-bakes) is not
//     bounded again: round 2's changes are themselves below the threshold's scale.
// The re-baked models are baked as tiles (server/bake/tiles.h) whose far field is the earlier
// bake's surfels: the recorded radiosity stands in for the world beyond the margin, exactly as
// the coarse cloud does in a tiled bake.
#ifndef CLOUDGI_SERVER_BAKE_INCREMENTAL_H_
#define CLOUDGI_SERVER_BAKE_INCREMENTAL_H_

#include <set>
#include <string>
#include <vector>

#include "common/scene.h"
#include "server/bake/bake_record.h"
#include "server/bake/change_bound.h"
#include "server/bake/indirect.h"
#include "server/bake/memory_plan.h"
#include "server/bake/tiles.h"

namespace cloudgi {

// Round 1. `bounds[i]` are the current models' world bounds (scene order), `margin` (m) the
// tiles' safety margin.
struct ReusePlan {
  std::string full;              // non-empty: every model is re-baked, and why
  std::vector<bool> rebake;      // per model, scene order
  std::vector<std::string> why;  // per re-baked model: the first reason found
  int Count() const;
};
ReusePlan PlanDirectReach(const Scene& scene, const std::vector<Bounds>& bounds,
                          const BakeBase& base, float margin);

// The surfel changes of the edits (their models' old and new surfels, last bounce's B) and of
// the models re-baked in place so far (`now`, their B₀), leaving out the edited models `except`
// (a tile that bakes them adds their changes itself).
ChangeBound EditSources(const BakeBase& base, const BakeRecord& now,
                        const std::set<std::string>& except);

// Round 2: for every model `plan` does not re-bake, the bound on its relative irradiance
// change (a fraction of its reference irradiance, change_bound.h) accumulated with what its
// record held: per surfel, and the largest of them (its lightmap interpolates its surfels).
// `now` holds the record entries this bake made for the models round 1 re-baked. The box bound
// is tried first; only a model it puts over `threshold` is bounded surfel by surfel.
struct Drift {
  double bound = 0;
  std::vector<float> surfels;
};
std::vector<Drift> IndirectChangeBound(const Scene& scene, const std::vector<Bounds>& bounds,
                                       const BakeBase& base, const ReusePlan& plan,
                                       const BakeRecord& now, float threshold);

// π × mean over the texels of their largest channel (lux): RecordedModel::mean_irradiance.
double MeanIrradiance(const Lightmap& lm);

// The tiles that bake the models with `rebake` set: tiled plans keep their grid (each tile's
// owned models narrowed to those), untiled ones get one tile of them. A tile's fine surfels are
// those of its re-baked models only: every other model's recorded surfels, at full resolution
// near the tile and merged into clusters further off (far_field.h), stand for the rest of the
// world with the radiosity each bounce saw in the earlier bake.
std::vector<Tile> TilesToRebake(const BakePlan& plan, const std::vector<bool>& rebake);

// The far field of an incremental round, in the scene's model order: the entries of `now` for
// the models with `fresh` set, else the earlier bake's, leaving out models in `stale` (edited:
// their earlier surfels are wrong) and models no longer in the scene.
CoarseCloud FarFieldFromRecord(const Scene& scene, const BakeRecord& earlier, const BakeRecord& now,
                               const std::vector<bool>& fresh, const std::set<std::string>& stale);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_INCREMENTAL_H_
