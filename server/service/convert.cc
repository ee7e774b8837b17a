#include "server/service/convert.h"

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>

#include <cmath>
#include <glm/gtc/type_ptr.hpp>
#include <set>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {

constexpr float kHalfPi = 1.57079632679f;
constexpr size_t kMaxIdBytes = 1024;

// Builds INVALID_ARGUMENT messages of the form "model 'Floor': field world: ...".
class Field {
 public:
  Field(absl::string_view kind, absl::string_view id) : label_(absl::StrCat(kind, " '", id, "'")) {}
  absl::Status Error(absl::string_view field, absl::string_view what) const {
    return absl::InvalidArgumentError(absl::StrCat(label_, ": field ", field, ": ", what));
  }
  absl::Status Finite(absl::string_view field, float v) const {
    if (!std::isfinite(v)) return Error(field, absl::StrCat("expected a finite number, got ", v));
    return absl::OkStatus();
  }
  absl::Status NonNegative(absl::string_view field, float v) const {
    RETURN_IF_ERROR(Finite(field, v));
    if (v < 0) return Error(field, absl::StrCat("must be >= 0, got ", v));
    return absl::OkStatus();
  }
  absl::Status InRange(absl::string_view field, float v, float lo, float hi) const {
    RETURN_IF_ERROR(Finite(field, v));
    if (v < lo || v > hi)
      return Error(field, absl::StrCat("must be in [", lo, ", ", hi, "], got ", v));
    return absl::OkStatus();
  }
  // An optional blob reference: empty hash (and size 0) = none.
  absl::Status BlobRef(absl::string_view field, const v1::Digest& d, bool required) const {
    if (d.hash().empty() && !required) {
      if (d.size() != 0) return Error(field, "size set without a hash");
      return absl::OkStatus();
    }
    if (!IsValidHash(d.hash())) {
      return Error(field,
                   absl::StrCat("digest hash '", d.hash(), "' is not 64 lowercase hex characters"));
    }
    if (d.size() <= 0) return Error(field, absl::StrCat("blob size must be > 0, got ", d.size()));
    return absl::OkStatus();
  }

 private:
  std::string label_;
};

absl::Status ValidateId(absl::string_view kind, const std::string& id) {
  if (id.empty()) return absl::InvalidArgumentError(absl::StrCat(kind, " with an empty id"));
  if (id.size() > kMaxIdBytes) {
    return absl::InvalidArgumentError(absl::StrCat(
        kind, " '", id.substr(0, 64), "...': field id: longer than ", kMaxIdBytes, " bytes"));
  }
  for (unsigned char c : id) {
    if (c < 0x20 || c == 0x7f) {
      return Field(kind, id).Error("id", "contains a control character");
    }
  }
  return absl::OkStatus();
}

v1::Vec3 Vec3ToProto(const glm::vec3& v) {
  v1::Vec3 p;
  p.set_x(v.x);
  p.set_y(v.y);
  p.set_z(v.z);
  return p;
}

absl::StatusOr<glm::vec3> Vec3FromProto(const Field& f, absl::string_view field,
                                        const v1::Vec3& p) {
  const glm::vec3 v(p.x(), p.y(), p.z());
  for (int i = 0; i < 3; ++i)
    RETURN_IF_ERROR(
        f.Finite(absl::StrCat(field, ".", absl::string_view("xyz").substr(i, 1)), v[i]));
  return v;
}

// `n` floats, each finite and within [lo, hi]; empty = the default.
template <int N>
absl::StatusOr<glm::vec<N, float>> FloatsFromProto(const Field& f, absl::string_view field,
                                                   const google::protobuf::RepeatedField<float>& r,
                                                   glm::vec<N, float> dflt, float lo, float hi) {
  if (r.empty()) return dflt;
  if (r.size() != N) return f.Error(field, absl::StrCat("expected ", N, " floats, got ", r.size()));
  glm::vec<N, float> v;
  for (int i = 0; i < N; ++i) {
    RETURN_IF_ERROR(f.InRange(absl::StrCat(field, "[", i, "]"), r[i], lo, hi));
    v[i] = r[i];
  }
  return v;
}

absl::StatusOr<Model> ModelFromProto(const v1::Model& p) {
  RETURN_IF_ERROR(ValidateId("model", p.id()));
  const Field f("model", p.id());
  Model m;
  m.id = p.id();
  if (p.name().size() > kMaxIdBytes) return f.Error("name", "too long");
  m.name = p.name();
  RETURN_IF_ERROR(f.BlobRef("mesh", p.mesh(), /*required=*/true));
  m.mesh = FromProto(p.mesh());
  for (int i = 0; i < p.material_ids_size(); ++i) {
    const std::string& mid = p.material_ids(i);
    if (mid.empty()) continue;  // "" = the default material
    if (!ValidateId("material", mid).ok()) {
      return f.Error(absl::StrCat("material_ids[", i, "]"), "not a valid material id");
    }
  }
  m.material_ids.assign(p.material_ids().begin(), p.material_ids().end());
  if (p.world().m_size() != 16) {
    return f.Error("world", absl::StrCat("expected 16 floats, got ", p.world().m_size()));
  }
  float* w = glm::value_ptr(m.world);
  for (int i = 0; i < 16; ++i) {
    RETURN_IF_ERROR(f.Finite(absl::StrCat("world[", i, "]"), p.world().m(i)));
    w[i] = p.world().m(i);
  }
  if (p.lightmap_size() < 0 || p.lightmap_size() > BakeSettings::kMaxSizeLimit) {
    return f.Error("lightmap_size", absl::StrCat("must be in [0, ", BakeSettings::kMaxSizeLimit,
                                                 "], got ", p.lightmap_size()));
  }
  m.lightmap_size = p.lightmap_size();
  RETURN_IF_ERROR(f.NonNegative("texel_density", p.texel_density()));
  m.texel_density = p.texel_density();
  m.casts_shadows = p.casts_shadows();
  m.receives_gi = p.receives_gi();
  return m;
}

absl::StatusOr<Material> MaterialFromProto(const v1::Material& p) {
  RETURN_IF_ERROR(ValidateId("material", p.id()));
  const Field f("material", p.id());
  Material m;
  m.id = p.id();
  ASSIGN_OR_RETURN(m.base_color_factor,
                   FloatsFromProto<4>(f, "base_color_factor", p.base_color_factor(),
                                      glm::vec4(1.0f), 0.0f, 1.0f));
  RETURN_IF_ERROR(f.BlobRef("base_color_texture", p.base_color_texture(), false));
  m.base_color_texture = FromProto(p.base_color_texture());
  if (p.base_color_texcoord() != 0 && p.base_color_texcoord() != 1) {
    return f.Error("base_color_texcoord",
                   absl::StrCat("must be 0 or 1, got ", p.base_color_texcoord()));
  }
  m.base_color_texcoord = p.base_color_texcoord();
  ASSIGN_OR_RETURN(m.emissive_factor, FloatsFromProto<3>(f, "emissive_factor", p.emissive_factor(),
                                                         glm::vec3(0.0f), 0.0f, 1e30f));
  RETURN_IF_ERROR(f.BlobRef("emissive_texture", p.emissive_texture(), false));
  m.emissive_texture = FromProto(p.emissive_texture());
  if (p.emissive_texcoord() != 0 && p.emissive_texcoord() != 1) {
    return f.Error("emissive_texcoord",
                   absl::StrCat("must be 0 or 1, got ", p.emissive_texcoord()));
  }
  m.emissive_texcoord = p.emissive_texcoord();
  RETURN_IF_ERROR(f.NonNegative("emissive_strength", p.emissive_strength()));
  m.emissive_strength = p.emissive_strength();
  if (!v1::AlphaMode_IsValid(p.alpha_mode())) {
    return f.Error("alpha_mode", absl::StrCat("unknown value ", p.alpha_mode()));
  }
  m.alpha_mode = static_cast<AlphaMode>(p.alpha_mode());
  RETURN_IF_ERROR(f.InRange("alpha_cutoff", p.alpha_cutoff(), 0.0f, 1.0f));
  m.alpha_cutoff = p.alpha_cutoff();
  m.double_sided = p.double_sided();
  RETURN_IF_ERROR(f.BlobRef("custom_glsl", p.custom_glsl(), false));
  return m;
}

absl::Status ValidateSpotCone(const Field& f, const v1::Light& p) {
  RETURN_IF_ERROR(f.InRange("inner_cone_angle", p.inner_cone_angle(), 0.0f, kHalfPi));
  RETURN_IF_ERROR(f.InRange("outer_cone_angle", p.outer_cone_angle(), 0.0f, kHalfPi));
  if (!(p.inner_cone_angle() < p.outer_cone_angle())) {
    return f.Error("inner_cone_angle",
                   absl::StrCat("must be < outer_cone_angle (", p.outer_cone_angle(), "), got ",
                                p.inner_cone_angle()));
  }
  return absl::OkStatus();
}

absl::StatusOr<Light> LightFromProto(const v1::Light& p) {
  RETURN_IF_ERROR(ValidateId("light", p.id()));
  const Field f("light", p.id());
  Light l;
  l.id = p.id();
  if (!v1::LightType_IsValid(p.type())) {
    return f.Error("type", absl::StrCat("unknown value ", p.type()));
  }
  l.type = static_cast<LightType>(p.type());
  ASSIGN_OR_RETURN(l.color, Vec3FromProto(f, "color", p.color()));
  for (int i = 0; i < 3; ++i) {
    RETURN_IF_ERROR(
        f.NonNegative(absl::StrCat("color.", absl::string_view("xyz").substr(i, 1)), l.color[i]));
  }
  RETURN_IF_ERROR(f.NonNegative("intensity", p.intensity()));
  l.intensity = p.intensity();
  RETURN_IF_ERROR(f.NonNegative("range", p.range()));
  l.range = p.range();
  if (l.type == LightType::kSpot) RETURN_IF_ERROR(ValidateSpotCone(f, p));
  l.inner_cone_angle = p.inner_cone_angle();
  l.outer_cone_angle = p.outer_cone_angle();
  RETURN_IF_ERROR(f.NonNegative("source_size", p.source_size()));
  l.source_size = p.source_size();
  l.casts_shadows = p.casts_shadows();
  ASSIGN_OR_RETURN(l.position, Vec3FromProto(f, "position", p.position()));
  ASSIGN_OR_RETURN(l.direction, Vec3FromProto(f, "direction", p.direction()));
  if (l.type != LightType::kPoint) {
    const float len = glm::length(l.direction);
    if (!(std::fabs(len - 1.0f) <= 1e-3f)) {
      return f.Error("direction", absl::StrCat("must be a unit vector, has length ", len));
    }
  }
  return l;
}

absl::StatusOr<Environment> EnvironmentFromProto(const v1::Environment& p) {
  const Field f("environment", "environment");
  Environment e;
  ASSIGN_OR_RETURN(e.sky_radiance, Vec3FromProto(f, "sky_radiance", p.sky_radiance()));
  for (int i = 0; i < 3; ++i) {
    RETURN_IF_ERROR(f.NonNegative(
        absl::StrCat("sky_radiance.", absl::string_view("xyz").substr(i, 1)), e.sky_radiance[i]));
  }
  return e;
}

absl::Status CheckMaterialRefs(const Scene& scene) {
  for (const auto& [id, model] : scene.models) {
    for (size_t i = 0; i < model.material_ids.size(); ++i) {
      const std::string& mid = model.material_ids[i];
      if (!mid.empty() && !scene.materials.count(mid)) {
        return Field("model", id)
            .Error(absl::StrCat("material_ids[", i, "]"),
                   absl::StrCat("unknown material '", mid, "'"));
      }
    }
  }
  return absl::OkStatus();
}

}  // namespace

v1::Digest ToProto(const Digest& d) {
  v1::Digest p;
  p.set_hash(d.hash);
  p.set_size(d.size);
  return p;
}

Digest FromProto(const v1::Digest& d) { return Digest{d.hash(), d.size()}; }

v1::Entity ToProto(const Model& m) {
  v1::Entity e;
  v1::Model* p = e.mutable_model();
  p->set_id(m.id);
  p->set_name(m.name);
  *p->mutable_mesh() = ToProto(m.mesh);
  for (const std::string& mid : m.material_ids) p->add_material_ids(mid);
  const float* w = glm::value_ptr(m.world);
  for (int i = 0; i < 16; ++i) p->mutable_world()->add_m(w[i]);
  p->set_lightmap_size(m.lightmap_size);
  p->set_texel_density(m.texel_density);
  p->set_casts_shadows(m.casts_shadows);
  p->set_receives_gi(m.receives_gi);
  return e;
}

v1::Entity ToProto(const Material& m) {
  v1::Entity e;
  v1::Material* p = e.mutable_material();
  p->set_id(m.id);
  for (int i = 0; i < 4; ++i) p->add_base_color_factor(m.base_color_factor[i]);
  if (!m.base_color_texture.empty())
    *p->mutable_base_color_texture() = ToProto(m.base_color_texture);
  p->set_base_color_texcoord(m.base_color_texcoord);
  for (int i = 0; i < 3; ++i) p->add_emissive_factor(m.emissive_factor[i]);
  if (!m.emissive_texture.empty()) *p->mutable_emissive_texture() = ToProto(m.emissive_texture);
  p->set_emissive_texcoord(m.emissive_texcoord);
  p->set_emissive_strength(m.emissive_strength);
  p->set_alpha_mode(static_cast<v1::AlphaMode>(m.alpha_mode));
  p->set_alpha_cutoff(m.alpha_cutoff);
  p->set_double_sided(m.double_sided);
  return e;
}

v1::Entity ToProto(const Light& l) {
  v1::Entity e;
  v1::Light* p = e.mutable_light();
  p->set_id(l.id);
  p->set_type(static_cast<v1::LightType>(l.type));
  *p->mutable_color() = Vec3ToProto(l.color);
  p->set_intensity(l.intensity);
  p->set_range(l.range);
  p->set_inner_cone_angle(l.inner_cone_angle);
  p->set_outer_cone_angle(l.outer_cone_angle);
  p->set_source_size(l.source_size);
  p->set_casts_shadows(l.casts_shadows);
  *p->mutable_position() = Vec3ToProto(l.position);
  *p->mutable_direction() = Vec3ToProto(l.direction);
  return e;
}

v1::Entity ToProto(const Environment& env) {
  v1::Entity e;
  *e.mutable_environment()->mutable_sky_radiance() = Vec3ToProto(env.sky_radiance);
  return e;
}

std::vector<v1::Entity> SceneToEntities(const Scene& scene) {
  // Kind order matches EntityKey's sort ("environment" < "light" < "material" < "model").
  std::vector<v1::Entity> out;
  out.push_back(ToProto(scene.environment));
  for (const auto& [id, l] : scene.lights) out.push_back(ToProto(l));
  for (const auto& [id, m] : scene.materials) out.push_back(ToProto(m));
  for (const auto& [id, m] : scene.models) out.push_back(ToProto(m));
  return out;
}

absl::Status ValidateEntity(const v1::Entity& e) {
  switch (e.kind_case()) {
    case v1::Entity::kModel:
      return ModelFromProto(e.model()).status();
    case v1::Entity::kMaterial:
      return MaterialFromProto(e.material()).status();
    case v1::Entity::kLight:
      return LightFromProto(e.light()).status();
    case v1::Entity::kEnvironment:
      return EnvironmentFromProto(e.environment()).status();
    case v1::Entity::KIND_NOT_SET:
      break;
  }
  return absl::InvalidArgumentError(
      "entity with no kind set (model, material, light, environment)");
}

absl::StatusOr<Scene> EntitiesToScene(const std::vector<v1::Entity>& entities) {
  Scene scene;
  bool have_env = false;
  for (const v1::Entity& e : entities) {
    const v1::EntityRef ref = RefOf(e);
    bool fresh = true;
    switch (e.kind_case()) {
      case v1::Entity::kModel: {
        ASSIGN_OR_RETURN(Model m, ModelFromProto(e.model()));
        fresh = scene.models.emplace(m.id, std::move(m)).second;
        break;
      }
      case v1::Entity::kMaterial: {
        ASSIGN_OR_RETURN(Material m, MaterialFromProto(e.material()));
        fresh = scene.materials.emplace(m.id, std::move(m)).second;
        break;
      }
      case v1::Entity::kLight: {
        ASSIGN_OR_RETURN(Light l, LightFromProto(e.light()));
        fresh = scene.lights.emplace(l.id, std::move(l)).second;
        break;
      }
      case v1::Entity::kEnvironment: {
        ASSIGN_OR_RETURN(scene.environment, EnvironmentFromProto(e.environment()));
        fresh = !have_env;
        have_env = true;
        break;
      }
      case v1::Entity::KIND_NOT_SET:
        return ValidateEntity(e);
    }
    if (!fresh) {
      return absl::InvalidArgumentError(absl::StrCat("duplicate entity '", EntityKey(ref), "'"));
    }
  }
  RETURN_IF_ERROR(CheckMaterialRefs(scene));
  return scene;
}

v1::BakeSettings ToProto(const BakeSettings& s) {
  v1::BakeSettings p;
  p.set_texel_density(s.texel_density);
  p.set_resolution(s.resolution);
  p.set_min_size(s.min_size);
  p.set_max_size(s.max_size);
  p.set_supersample(s.supersample);
  p.set_bounces(s.bounces);
  p.set_exact(s.exact);
  p.set_indirect_resolution_scale(s.indirect_resolution_scale);
  p.set_sun_shadow_cache_mb(s.sun_shadow_cache_bytes >> 20);
  p.set_tile_size(s.tile_size);
  p.set_tile_margin(s.tile_margin);
  p.set_memory_budget_mb(s.memory_budget_bytes >> 20);
  p.set_reuse_threshold(s.reuse_threshold);
  return p;
}

absl::StatusOr<BakeSettings> FromProto(const v1::BakeSettings& p) {
  const Field f("bake settings", "request");
  const int kMax = BakeSettings::kMaxSizeLimit;
  BakeSettings s;
  if (p.texel_density() != 0.0f) {
    RETURN_IF_ERROR(f.InRange("texel_density", p.texel_density(), 1e-3f, 1e5f));
    s.texel_density = p.texel_density();
  }
  auto size_field = [&](absl::string_view name, int v, int* out) -> absl::Status {
    if (v == 0) return absl::OkStatus();
    if (v < 1 || v > kMax)
      return f.Error(name, absl::StrCat("must be in [1, ", kMax, "], got ", v));
    *out = v;
    return absl::OkStatus();
  };
  RETURN_IF_ERROR(size_field("resolution", p.resolution(), &s.resolution));
  RETURN_IF_ERROR(size_field("min_size", p.min_size(), &s.min_size));
  RETURN_IF_ERROR(size_field("max_size", p.max_size(), &s.max_size));
  if (s.min_size > s.max_size) {
    return f.Error("min_size",
                   absl::StrCat("must be <= max_size (", s.max_size, "), got ", s.min_size));
  }
  if (p.supersample() != 0) {
    if (p.supersample() < 1 || p.supersample() > 8) {
      return f.Error("supersample", absl::StrCat("must be in [1, 8], got ", p.supersample()));
    }
    s.supersample = p.supersample();
  }
  if (p.bounces() < 0 || p.bounces() > 16) {
    return f.Error("bounces", absl::StrCat("must be in [0, 16], got ", p.bounces()));
  }
  s.bounces = p.bounces();
  s.exact = p.exact();
  if (p.indirect_resolution_scale() != 0.0f) {
    // > 0 and <= 1 (NaN fails both): the surfel raster is never finer than the lightmap.
    if (!(p.indirect_resolution_scale() > 0.0f && p.indirect_resolution_scale() <= 1.0f)) {
      return f.Error("indirect_resolution_scale",
                     absl::StrCat("must be in (0, 1], got ", p.indirect_resolution_scale()));
    }
    s.indirect_resolution_scale = p.indirect_resolution_scale();
  }
  if (p.sun_shadow_cache_mb() != 0) {
    constexpr int64_t kMinMb = 16, kMaxMb = int64_t{1} << 20;
    if (p.sun_shadow_cache_mb() < kMinMb || p.sun_shadow_cache_mb() > kMaxMb) {
      return f.Error("sun_shadow_cache_mb", absl::StrCat("must be in [", kMinMb, ", ", kMaxMb,
                                                         "], got ", p.sun_shadow_cache_mb()));
    }
    s.sun_shadow_cache_bytes = p.sun_shadow_cache_mb() << 20;
  }
  // Finite and in range (NaN fails the comparisons).
  if (!(p.tile_size() >= 0.0f && p.tile_size() <= 1e6f)) {
    return f.Error("tile_size", absl::StrCat("must be in [0, 1e6] m, got ", p.tile_size()));
  }
  if (!(p.tile_margin() >= 0.0f && p.tile_margin() <= 1e6f)) {
    return f.Error("tile_margin", absl::StrCat("must be in [0, 1e6] m, got ", p.tile_margin()));
  }
  s.tile_size = p.tile_size();
  s.tile_margin = p.tile_margin();
  if (p.memory_budget_mb() != 0) {
    constexpr int64_t kMinMb = 64, kMaxMb = int64_t{1} << 24;
    if (p.memory_budget_mb() < kMinMb || p.memory_budget_mb() > kMaxMb) {
      return f.Error("memory_budget_mb", absl::StrCat("must be in [", kMinMb, ", ", kMaxMb,
                                                      "] MiB, got ", p.memory_budget_mb()));
    }
    s.memory_budget_bytes = p.memory_budget_mb() << 20;
  }
  if (p.reuse_threshold() != 0.0f) {
    if (!(p.reuse_threshold() >= 0.0f && p.reuse_threshold() <= 1.0f)) {
      return f.Error("reuse_threshold",
                     absl::StrCat("must be in [0, 1], got ", p.reuse_threshold()));
    }
    s.reuse_threshold = p.reuse_threshold();
  }
  return s;
}

v1::EntityRef RefOf(const v1::Entity& e) {
  v1::EntityRef r;
  switch (e.kind_case()) {
    case v1::Entity::kModel:
      r.set_kind(v1::EntityRef::KIND_MODEL);
      r.set_id(e.model().id());
      break;
    case v1::Entity::kMaterial:
      r.set_kind(v1::EntityRef::KIND_MATERIAL);
      r.set_id(e.material().id());
      break;
    case v1::Entity::kLight:
      r.set_kind(v1::EntityRef::KIND_LIGHT);
      r.set_id(e.light().id());
      break;
    case v1::Entity::kEnvironment:
      r.set_kind(v1::EntityRef::KIND_ENVIRONMENT);
      r.set_id("environment");
      break;
    case v1::Entity::KIND_NOT_SET:
      break;
  }
  return r;
}

std::string EntityKey(const v1::EntityRef& ref) {
  switch (ref.kind()) {
    case v1::EntityRef::KIND_MODEL:
      return absl::StrCat("model/", ref.id());
    case v1::EntityRef::KIND_MATERIAL:
      return absl::StrCat("material/", ref.id());
    case v1::EntityRef::KIND_LIGHT:
      return absl::StrCat("light/", ref.id());
    case v1::EntityRef::KIND_ENVIRONMENT:
      return absl::StrCat("environment/", ref.id());
    default:
      return absl::StrCat("unknown/", ref.id());
  }
}

std::string DeterministicBytes(const google::protobuf::MessageLite& message) {
  std::string out;
  {
    google::protobuf::io::StringOutputStream sos(&out);
    google::protobuf::io::CodedOutputStream cos(&sos);
    cos.SetSerializationDeterministic(true);
    message.SerializeToCodedStream(&cos);
  }
  return out;
}

std::string EntityDigest(const v1::Entity& e) { return Sha256Hex(DeterministicBytes(e)); }

std::vector<Digest> BlobsOf(const v1::Entity& e) {
  std::vector<Digest> out;
  auto add = [&](const v1::Digest& d) {
    if (!d.hash().empty()) out.push_back(FromProto(d));
  };
  if (e.has_model()) add(e.model().mesh());
  if (e.has_material()) {
    add(e.material().base_color_texture());
    add(e.material().emissive_texture());
    add(e.material().custom_glsl());
  }
  return out;
}

}  // namespace cloudgi
