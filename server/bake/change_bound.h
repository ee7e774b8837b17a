// The bound on how much an edit changes the indirect irradiance somewhere else (issue 6;
// design §4 "What a change touches"): ΔE ≤ Σ A·|ΔB| / (π·d²) over the surfels that changed,
// refined by the cosines and by how far each surfel moved (ChangeBound::Add says how).
// Incremental bakes use it per model (reuse a lightmap or re-bake it) and per surfel of a
// re-baked model (gather again, or keep the recorded irradiance).
#ifndef CLOUDGI_SERVER_BAKE_CHANGE_BOUND_H_
#define CLOUDGI_SERVER_BAKE_CHANGE_BOUND_H_

#include <cstdint>
#include <glm/glm.hpp>
#include <vector>

#include "server/bake/bake_record.h"
#include "server/bake/lights.h"

namespace cloudgi {

// The largest of r, g, b: bounds and thresholds are per channel, on the worst one.
inline float MaxChannel(const glm::vec3& v) { return std::max(v.r, std::max(v.g, v.b)); }

class ChangeBound {
 public:
  // One surfel's change: from (p0, n0) with power Φ0 = A·B (lm, per channel) to (p1, n1) with
  // Φ1. Its light at a receiver at distance d changes by
  //   c·(Φ1 − Φ0) / (π·d²)                       (signed, per channel: the change of power)
  //   ± max(Φ0, Φ1) · min(2c, 4δ/d + |n1 − n0|) / (π·d²)     (either sign: the move)
  // at most, c the product of the largest source and receiver cosines of the two positions (0:
  // behind), δ = |p1 − p0|: 1/d² changes by at most 2δ/d of itself, each cosine by δ/d, and the
  // source cosine by the normal's turn; 2c is the old plus the new contribution. Visibility is
  // taken as an unknown in [0, 1] (the shadow volumes of incremental.h hold the direct
  // changes), so the signed terms of many surfels cannot add up to more than the larger of
  // their gains and their losses: a moved shadow's lit and darkened patches do not add.
  // Returns the change's index (for AtPoint's `skip`), or SIZE_MAX when nothing changed.
  size_t Add(const glm::vec3& p0, const glm::vec3& n0, const glm::vec3& phi0, const glm::vec3& p1,
             const glm::vec3& n1, const glm::vec3& phi1);
  // A model's change. `before`/`after` may be null (added, removed); surfels pair up by index
  // when both have as many (the same mesh and raster), else each side counts alone. `first`:
  // compare B₀ (emission + ρ·E_direct, what a moved shadow changes), else the last bounce's B.
  void AddModel(const RecordedModel* before, const RecordedModel* after, bool first);

  // The bound (lux) at a receiver box (receiver cosine 1) or at a point with unit normal n;
  // infinite where a changed surfel is within 1 mm.
  double AtBox(const Bounds& box) const;
  // `skip`: one change left out (a surfel's own: its radiosity is not its irradiance).
  double AtPoint(const glm::vec3& p, const glm::vec3& n, size_t skip = SIZE_MAX) const;
  bool empty() const { return sources_.empty(); }

 private:
  struct Source {
    glm::vec3 p0, n0, p1, n1;
    glm::vec3 phi0, phi1;
  };
  // The changes' light at one receiver: |ΔE| ≤ max over channels of max(gains, losses), plus
  // the terms of either sign.
  class Sum {
   public:
    // d0, c0 and d1, c1: the distance and the cosine bound (source × receiver) of the old and
    // the new position. Takes the tighter of the change as a move and as a removal plus an
    // addition (by their summed magnitude: either is a bound).
    void Add(const Source& s, float d0, float c0, float d1, float c1);
    double Bound() const;

   private:
    glm::dvec3 gain_{0.0}, loss_{0.0};
    double unsigned_ = 0;
  };
  std::vector<Source> sources_;
};

// What a change's light gains by bouncing on: 1 / (1 − ρ̄), ρ̄ the record's mean surfel albedo
// (area-weighted, largest channel, at most 0.9).
double InterreflectionFactor(const BakeRecord& record);
// The irradiance (lux) a relative bound is taken of is a model's mean irradiance, but never
// below this floor, 1% of the record's mean over models: an unlit corner is not re-baked for
// every change anywhere.
double IrradianceFloor(const BakeRecord& record);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_CHANGE_BOUND_H_
