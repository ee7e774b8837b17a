#include "server/bake/tile_digest.h"

#include <cstring>
#include <set>

#include "server/bake/canon.h"

namespace cloudgi {
namespace {

bool Reaches(const Light& light, const Bounds& b) {
  if (light.type == LightType::kDirectional || light.range <= 0) return true;
  const glm::vec3 d =
      glm::max(glm::max(b.lo - light.position, light.position - b.hi), glm::vec3(0));
  return glm::length(d) < light.range;
}

}  // namespace

std::string FarFieldDigest(const BakeInput& input, const std::string& coarse_bytes) {
  Canon c;
  c.Str("cloudgi-far-field-v1");
  c.Str(coarse_bytes);
  bool sun = false;
  for (const auto& [id, light] : input.scene.lights) {
    sun = sun || (light.type == LightType::kDirectional && light.casts_shadows);
  }
  c.Int(sun);
  for (const auto& [id, model] : input.scene.models) {
    if (sun && model.casts_shadows) c.Model(model, input.scene);
  }
  return c.Finish();
}

TileDigests DigestTile(const BakeInput& input, const std::vector<Bounds>& model_bounds,
                       const Tile& tile, float tile_size, float tile_margin,
                       int64_t sun_cache_bytes, const std::string& far_digest) {
  std::vector<const Model*> models;
  for (const auto& [id, model] : input.scene.models) models.push_back(&model);
  Canon c;
  c.Str("cloudgi-tile-v1");
  c.Settings(input.settings);
  c.Int(sun_cache_bytes);
  c.Float(tile_size), c.Float(tile_margin), c.Int(tile.cell.x), c.Int(tile.cell.y);
  c.Vec(input.scene.environment.sky_radiance);
  const std::vector<size_t>& nearby = tile.nearby.empty() ? tile.owned : tile.nearby;
  c.Int(static_cast<int64_t>(tile.owned.size()));
  for (const size_t m : tile.owned) c.Str(models[m]->id);
  c.Int(static_cast<int64_t>(nearby.size()));
  for (const size_t m : nearby) c.Model(*models[m], input.scene);
  // The lights that reach a nearby model, and the casters of their shadows within range.
  std::set<size_t> casters;
  for (const auto& [id, light] : input.scene.lights) {
    bool reaches = false;
    for (const size_t m : nearby) reaches = reaches || Reaches(light, model_bounds[m]);
    if (!reaches) continue;
    c.Light(light);
    if (!light.casts_shadows || light.type == LightType::kDirectional) continue;  // far digest
    for (size_t m = 0; m < models.size(); ++m) {
      if (models[m]->casts_shadows && Reaches(light, model_bounds[m])) casters.insert(m);
    }
  }
  c.Int(static_cast<int64_t>(casters.size()));
  for (const size_t m : casters) c.Model(*models[m], input.scene);
  TileDigests out;
  out.near = c.Finish();
  Canon all;
  all.Str(out.near);
  all.Str(far_digest);
  out.inputs = all.Finish();
  return out;
}

}  // namespace cloudgi
