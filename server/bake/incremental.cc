#include "server/bake/incremental.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {

constexpr float kPi = 3.14159265358979f;
struct Sphere {
  glm::vec3 centre;
  float radius;
};
Sphere SphereOf(const Bounds& b) { return {0.5f * (b.lo + b.hi), 0.5f * glm::length(b.hi - b.lo)}; }

bool Overlap(const Bounds& a, const Bounds& b) {
  return glm::all(glm::lessThanEqual(a.lo, b.hi)) && glm::all(glm::lessThanEqual(b.lo, a.hi));
}

Bounds Expand(const Bounds& b, float by) { return {b.lo - glm::vec3(by), b.hi + glm::vec3(by)}; }

// Does `m` meet the volume `x` sweeps along the light's travel direction `dir` (its sun shadow)?
// Bounding spheres: conservative.
bool InSunShadow(const Bounds& x, const glm::vec3& dir, const Bounds& m) {
  const Sphere sx = SphereOf(x), sm = SphereOf(m);
  const glm::vec3 v = sm.centre - sx.centre;
  const float t = glm::dot(v, dir);
  const float d = t < 0 ? glm::length(v) : glm::length(v - t * dir);
  return d <= sx.radius + sm.radius;
}

// Does `m` meet the shadow cone that `x` casts from a point light at `p`?
bool InShadowCone(const glm::vec3& p, const Bounds& x, const Bounds& m) {
  const Sphere sx = SphereOf(x), sm = SphereOf(m);
  const glm::vec3 v = sx.centre - p, w = sm.centre - p;
  const float dx = glm::length(v), dm = glm::length(w);
  if (dx <= sx.radius || dm <= sm.radius) return true;
  if (dm + sm.radius < dx - sx.radius) return false;  // wholly nearer the light than x
  const float cos_angle = std::clamp(glm::dot(v, w) / (dx * dm), -1.0f, 1.0f);
  return std::acos(cos_angle) <= std::asin(sx.radius / dx) + std::asin(sm.radius / dm);
}

bool Reaches(const Light& light, const Bounds& b) {
  if (light.type == LightType::kDirectional || light.range <= 0) return true;
  return glm::length(glm::clamp(light.position, b.lo, b.hi) - light.position) < light.range;
}

}  // namespace

int ReusePlan::Count() const {
  return static_cast<int>(std::count(rebake.begin(), rebake.end(), true));
}

ReusePlan PlanDirectReach(const Scene& scene, const std::vector<Bounds>& bounds,
                          const BakeBase& base, float margin) {
  ReusePlan plan;
  const size_t count = scene.models.size();
  plan.rebake.assign(count, false);
  plan.why.assign(count, "");
  if (base.changes.environment) plan.full = "the environment changed";
  for (const std::string& id : base.changes.lights) {
    for (const Scene* s : {&base.scene, &scene}) {
      auto it = s->lights.find(id);
      if (it == s->lights.end() || !plan.full.empty()) continue;
      if (it->second.type == LightType::kDirectional) {
        plan.full = absl::StrCat("sun '", id, "' changed");
      } else if (it->second.range <= 0) {
        plan.full = absl::StrCat("light '", id, "' changed and has no range");
      }
    }
  }
  if (!plan.full.empty()) {
    plan.rebake.assign(count, true);
    plan.why.assign(count, plan.full);
    return plan;
  }
  // The old and new bounds of every edited model.
  std::vector<std::pair<std::string, Bounds>> edited;
  std::map<std::string, size_t> index;
  {
    size_t i = 0;
    for (const auto& [id, model] : scene.models) index[id] = i++;
  }
  for (const std::string& id : base.changes.models) {
    if (auto it = base.record.models.find(id); it != base.record.models.end()) {
      edited.emplace_back(id, it->second.bounds);
    }
    if (auto it = index.find(id); it != index.end()) edited.emplace_back(id, bounds[it->second]);
  }
  std::vector<const Light*> suns, lamps;  // shadowed, unchanged (changed ones re-bake their range)
  for (const auto& [id, light] : scene.lights) {
    if (!light.casts_shadows || base.changes.lights.count(id)) continue;
    (light.type == LightType::kDirectional ? suns : lamps).push_back(&light);
  }
  size_t i = 0;
  for (const auto& [id, model] : scene.models) {
    const Bounds& b = bounds[i];
    std::string why;
    if (base.changes.models.count(id)) {
      why = "edited";
    } else if (!base.record.models.count(id)) {
      why = "not in the earlier bake";
    }
    for (size_t e = 0; why.empty() && e < edited.size(); ++e) {
      const auto& [xid, x] = edited[e];
      if (Overlap(Expand(b, margin), x)) {
        why = absl::StrCat("within the margin of model '", xid, "'");
        break;
      }
      for (const Light* sun : suns) {
        if (InSunShadow(x, glm::normalize(sun->direction), b)) {
          why = absl::StrCat("in the shadow of model '", xid, "' from sun '", sun->id, "'");
          break;
        }
      }
      for (const Light* lamp : lamps) {
        if (why.empty() && Reaches(*lamp, x) && Reaches(*lamp, b) &&
            InShadowCone(lamp->position, x, b)) {
          why = absl::StrCat("in the shadow of model '", xid, "' from light '", lamp->id, "'");
        }
      }
    }
    for (const std::string& lid : base.changes.lights) {
      if (!why.empty()) break;
      for (const Scene* s : {&base.scene, &scene}) {
        auto it = s->lights.find(lid);
        if (it != s->lights.end() && Reaches(it->second, b)) {
          why = absl::StrCat("in range of light '", lid, "'");
          break;
        }
      }
    }
    plan.rebake[i] = !why.empty();
    plan.why[i] = std::move(why);
    ++i;
  }
  return plan;
}

ChangeBound EditSources(const BakeBase& base, const BakeRecord& now,
                        const std::set<std::string>& except) {
  ChangeBound bound;
  const auto find = [](const BakeRecord& r, const std::string& id) -> const RecordedModel* {
    auto it = r.models.find(id);
    return it == r.models.end() ? nullptr : &it->second;
  };
  for (const std::string& id : base.changes.models) {
    if (!except.count(id)) bound.AddModel(find(base.record, id), find(now, id), /*first=*/false);
  }
  for (const auto& [id, m] : now.models) {
    if (!base.changes.models.count(id)) bound.AddModel(find(base.record, id), &m, /*first=*/true);
  }
  return bound;
}

std::vector<Drift> IndirectChangeBound(const Scene& scene, const std::vector<Bounds>& bounds,
                                       const BakeBase& base, const ReusePlan& plan,
                                       const BakeRecord& now, float threshold) {
  const ChangeBound change = EditSources(base, now, {});
  const double bounce = InterreflectionFactor(base.record), floor = IrradianceFloor(base.record);
  std::vector<Drift> out(scene.models.size());
  size_t i = 0;
  for (const auto& [id, model] : scene.models) {
    const size_t k = i++;
    if (plan.rebake[k]) continue;
    const RecordedModel& rec = base.record.models.at(id);  // PlanDirectReach re-bakes the rest
    const double ref = std::max(rec.mean_irradiance, floor);
    // The whole box first (cheap); where that is over the threshold, each surfel (the light the
    // lightmap interpolates), with its own cosine and distance.
    const float box = static_cast<float>(bounce * change.AtBox(bounds[k]) / ref);
    Drift& d = out[k];
    d.surfels = rec.drift;
    for (float& v : d.surfels) v += box;
    d.bound = rec.reuse_bound + box;
    if (!(d.bound > threshold)) continue;
    d.bound = 0;
    for (size_t j = 0; j < rec.surfels.size(); ++j) {
      d.surfels[j] =
          rec.drift[j] +
          static_cast<float>(bounce *
                             change.AtPoint(rec.surfels[j].position, rec.surfels[j].normal) / ref);
      d.bound = std::max<double>(d.bound, d.surfels[j]);
    }
  }
  return out;
}

double MeanIrradiance(const Lightmap& lm) {
  if (lm.width <= 0 || lm.height <= 0) return 0;
  double sum = 0;
  for (int y = 0; y < lm.height; ++y) {
    for (int x = 0; x < lm.width; ++x) sum += MaxChannel(lm.At(x, y));
  }
  return kPi * sum / (static_cast<double>(lm.width) * lm.height);
}

std::vector<Tile> TilesToRebake(const BakePlan& plan, const std::vector<bool>& rebake) {
  std::vector<Tile> out;
  const std::vector<Tile> whole = {Tile{}};  // untiled: one tile of every re-baked model
  for (const Tile& tile : plan.tiled ? plan.tiles : whole) {
    Tile t = tile;
    t.owned.clear();
    for (size_t m = 0; m < rebake.size(); ++m) {
      const bool in_tile =
          !plan.tiled || std::find(tile.owned.begin(), tile.owned.end(), m) != tile.owned.end();
      if (in_tile && rebake[m]) t.owned.push_back(m);
    }
    t.nearby = t.owned;
    if (!t.owned.empty()) out.push_back(std::move(t));
  }
  return out;
}

CoarseCloud FarFieldFromRecord(const Scene& scene, const BakeRecord& earlier, const BakeRecord& now,
                               const std::vector<bool>& fresh, const std::set<std::string>& stale) {
  std::vector<const RecordedModel*> from;
  size_t bounces = 0;
  for (const auto& [id, model] : scene.models) {
    const RecordedModel* m = nullptr;
    if (fresh[from.size()]) {
      if (auto it = now.models.find(id); it != now.models.end()) m = &it->second;
    } else if (!stale.count(id)) {
      if (auto it = earlier.models.find(id); it != earlier.models.end()) m = &it->second;
    }
    from.push_back(m);
    if (m) bounces = std::max(bounces, m->radiosity.size());
  }
  CoarseCloud cloud;
  cloud.radiosity.resize(bounces);
  for (size_t i = 0; i < from.size(); ++i) {
    const RecordedModel* m = from[i];
    if (!m || m->radiosity.size() != bounces) continue;  // no surfels (or none recorded)
    for (size_t s = 0; s < m->surfels.size(); ++s) {
      if (m->hidden[s]) continue;
      cloud.surfels.push_back(m->surfels[s]);
      cloud.models.push_back(static_cast<int32_t>(i));
      for (size_t k = 0; k < bounces; ++k) cloud.radiosity[k].push_back(m->radiosity[k][s]);
    }
  }
  return cloud;
}

}  // namespace cloudgi
