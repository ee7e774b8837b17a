#include "server/bake/tile_digest.h"

#include <cstring>
#include <set>

#include "common/digest.h"

namespace cloudgi {
namespace {

// Typed, length-prefixed fields into one SHA-256: no two different inputs share bytes.
class Canon {
 public:
  void Str(const std::string& s) {
    Int(static_cast<int64_t>(s.size()));
    h_.Update(s);
  }
  void Int(int64_t v) { h_.Update(&v, sizeof(v)); }
  void Float(float v) {
    uint32_t bits = 0;
    std::memcpy(&bits, &v, sizeof(bits));
    h_.Update(&bits, sizeof(bits));
  }
  template <int N>
  void Vec(const glm::vec<N, float>& v) {
    for (int i = 0; i < N; ++i) Float(v[i]);
  }
  void Mat(const glm::mat4& m) {
    for (int c = 0; c < 4; ++c) Vec(m[c]);
  }
  void Digest(const cloudgi::Digest& d) {
    Str(d.hash);
    Int(d.size);
  }
  std::string Finish() { return h_.FinishHex(); }

  void Settings(const BakeSettings& s) {
    Float(s.texel_density), Int(s.resolution), Int(s.min_size), Int(s.max_size);
    Int(s.supersample), Int(s.bounces), Float(s.indirect_resolution_scale), Int(s.exact);
    Float(s.far_cluster_ratio), Int(s.stitch_seams), Int(s.chunk_samples);
    Vec(s.tile_origin);
  }
  void Material(const cloudgi::Material& m) {
    Str(m.id), Vec(m.base_color_factor), Digest(m.base_color_texture), Int(m.base_color_texcoord);
    Vec(m.emissive_factor), Digest(m.emissive_texture), Int(m.emissive_texcoord);
    Float(m.emissive_strength), Int(static_cast<int>(m.alpha_mode)), Float(m.alpha_cutoff);
    Int(m.double_sided);
  }
  void Model(const cloudgi::Model& m, const Scene& scene) {
    Str(m.id), Digest(m.mesh), Mat(m.world), Int(m.lightmap_size), Float(m.texel_density);
    Int(m.casts_shadows), Int(m.receives_gi), Int(static_cast<int64_t>(m.material_ids.size()));
    for (const std::string& id : m.material_ids) {
      Str(id);
      if (!id.empty()) Material(scene.materials.at(id));
    }
  }
  void Light(const cloudgi::Light& l) {
    Str(l.id), Int(static_cast<int>(l.type)), Vec(l.color), Float(l.intensity), Float(l.range);
    Float(l.inner_cone_angle), Float(l.outer_cone_angle), Float(l.source_size);
    Int(l.casts_shadows), Vec(l.position), Vec(l.direction);
  }

 private:
  Sha256 h_;
};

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
