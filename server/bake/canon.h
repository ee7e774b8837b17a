// Canonical digests of bake inputs: typed, length-prefixed fields into one SHA-256, shared by
// the tile digests (tile_digest.h) and the derived-data keys of shadow maps (sun_shadow.h,
// shadow_maps.h).
#ifndef CLOUDGI_SERVER_BAKE_CANON_H_
#define CLOUDGI_SERVER_BAKE_CANON_H_

#include <cstdint>
#include <cstring>
#include <glm/glm.hpp>
#include <string>

#include "common/digest.h"
#include "common/scene.h"

namespace cloudgi {

// Typed, length-prefixed fields into one SHA-256: no two different inputs share bytes.
class Canon {
 public:
  void Str(const std::string& s) {
    Int(static_cast<int64_t>(s.size()));
    h_.Update(s);
  }
  void Int(int64_t v) { h_.Update(&v, sizeof(v)); }
  void Double(double v) {
    uint64_t bits = 0;
    std::memcpy(&bits, &v, sizeof(bits));
    h_.Update(&bits, sizeof(bits));
  }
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

// The digest of what a model's shadow depends on: its mesh, transform, flags and materials.
inline std::string CasterKey(const Model& model, const Scene& scene) {
  Canon c;
  c.Str("cloudgi-caster-v1");
  c.Model(model, scene);
  return c.Finish();
}

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_CANON_H_
