#include "server/bake/validate.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {

bool Finite(float v) { return std::isfinite(v); }
template <int N>
bool Finite(const glm::vec<N, float>& v) {
  for (int i = 0; i < N; ++i) {
    if (!std::isfinite(v[i])) return false;
  }
  return true;
}
bool Finite(const glm::mat4& m) {
  for (int c = 0; c < 4; ++c) {
    if (!Finite(m[c])) return false;
  }
  return true;
}

absl::Status Bad(absl::string_view kind, absl::string_view id, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(kind, " '", id, "': ", what));
}

absl::Status ValidateTextureRef(const BakeInput& input, const Material& m, const Digest& texture,
                                int texcoord, absl::string_view field) {
  if (texcoord != 0 && texcoord != 1) {
    return Bad("material", m.id, absl::StrCat(field, "_texcoord must be 0 or 1, got ", texcoord));
  }
  if (texture.empty()) return absl::OkStatus();
  const auto it = input.textures.find(texture.hash);
  if (it == input.textures.end()) {
    return Bad("material", m.id,
               absl::StrCat(field, "_texture ", texture.ToString(),
                            " is not among the bake's decoded textures"));
  }
  const Image8& img = it->second;
  if (img.width <= 0 || img.height <= 0 || img.width > kMaxTextureDim ||
      img.height > kMaxTextureDim ||
      img.rgba.size() != static_cast<size_t>(img.width) * img.height * 4) {
    return Bad("material", m.id,
               absl::StrCat(field, "_texture ", texture.ToString(), " has bad dimensions ",
                            img.width, "x", img.height));
  }
  return absl::OkStatus();
}

absl::Status ValidateMaterial(const BakeInput& input, const std::string& key, const Material& m) {
  if (m.id != key) return Bad("material", key, absl::StrCat("id field is '", m.id, "'"));
  if (!Finite(m.base_color_factor)) return Bad("material", key, "base_color_factor not finite");
  if (!Finite(m.emissive_factor)) return Bad("material", key, "emissive_factor not finite");
  if (!Finite(m.emissive_strength) || m.emissive_strength < 0) {
    return Bad("material", key, "emissive_strength must be finite and >= 0");
  }
  RETURN_IF_ERROR(
      ValidateTextureRef(input, m, m.base_color_texture, m.base_color_texcoord, "base_color"));
  return ValidateTextureRef(input, m, m.emissive_texture, m.emissive_texcoord, "emissive");
}

absl::Status ValidateLight(const std::string& key, const Light& l) {
  if (l.id != key) return Bad("light", key, absl::StrCat("id field is '", l.id, "'"));
  if (l.type != LightType::kPoint && l.type != LightType::kSpot &&
      l.type != LightType::kDirectional) {
    return Bad("light", key, absl::StrCat("unknown type ", static_cast<int>(l.type)));
  }
  if (!Finite(l.color) || l.color.r < 0 || l.color.g < 0 || l.color.b < 0) {
    return Bad("light", key, "color must be finite and >= 0");
  }
  if (!Finite(l.intensity) || l.intensity < 0) {
    return Bad("light", key, absl::StrCat("intensity must be finite and >= 0, got ", l.intensity));
  }
  if (!Finite(l.range) || l.range < 0) {
    return Bad("light", key, absl::StrCat("range must be finite and >= 0, got ", l.range));
  }
  if (!Finite(l.position)) return Bad("light", key, "position not finite");
  // Radius (m) for point/spot; angular diameter (rad) for a sun, whose penumbra uses
  // tan(source_size / 2): kept well below a hemisphere.
  const float max_source = l.type == LightType::kDirectional ? 0.5f : 1e6f;
  if (!Finite(l.source_size) || l.source_size < 0 || l.source_size > max_source) {
    return Bad("light", key,
               absl::StrCat("source_size must be finite and in [0, ", max_source, "], got ",
                            l.source_size));
  }
  if (l.type != LightType::kPoint && (!Finite(l.direction) || glm::length(l.direction) < 1e-6f)) {
    return Bad("light", key, "direction must be finite and non-zero");
  }
  if (l.type == LightType::kSpot &&
      !(l.inner_cone_angle >= 0 && l.inner_cone_angle <= l.outer_cone_angle &&
        l.outer_cone_angle <= 1.5707964f && l.outer_cone_angle > 0)) {
    return Bad("light", key,
               absl::StrCat("cone angles need 0 <= inner_cone_angle <= outer_cone_angle <= pi/2 "
                            "and outer > 0, got inner ",
                            l.inner_cone_angle, ", outer ", l.outer_cone_angle));
  }
  return absl::OkStatus();
}

absl::Status ValidateModelMaterials(const BakeInput& input, const Model& m, const MeshData& mesh) {
  if (!m.material_ids.empty() && m.material_ids.size() != mesh.primitives.size()) {
    return Bad("model", m.id,
               absl::StrCat("material_ids has ", m.material_ids.size(), " entries but mesh '",
                            m.name, "' has ", mesh.primitives.size(), " primitives"));
  }
  for (size_t i = 0; i < m.material_ids.size(); ++i) {
    const std::string& id = m.material_ids[i];
    if (id.empty()) continue;
    const auto it = input.scene.materials.find(id);
    if (it == input.scene.materials.end()) {
      return Bad("model", m.id,
                 absl::StrCat("material_ids[", i, "] = '", id, "' is not a material of the scene"));
    }
    const Material& mat = it->second;
    const bool needs_uv0 = (!mat.base_color_texture.empty() && mat.base_color_texcoord == 0) ||
                           (!mat.emissive_texture.empty() && mat.emissive_texcoord == 0);
    if (needs_uv0 && mesh.uv0.empty()) {
      return Bad(
          "model", m.id,
          absl::StrCat("material '", id, "' samples TEXCOORD_0 but mesh '", m.name, "' has none"));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateModel(const BakeInput& input, const std::string& key, const Model& m) {
  if (m.id != key) return Bad("model", key, absl::StrCat("id field is '", m.id, "'"));
  if (m.mesh.empty() || (!input.meshes.count(m.mesh.hash) && input.mesh_source == nullptr)) {
    return Bad("model", key, absl::StrCat("mesh ", m.mesh.ToString(), " not found"));
  }
  // A source's meshes are read here one at a time, each dropped from memory before the next.
  absl::StatusOr<std::shared_ptr<const MeshData>> held = MeshOf(input, m);
  if (!held.ok()) return held.status();  // a store that cannot read is not a bad request
  const MeshData& mesh = **held;
  RETURN_IF_ERROR(ValidateMesh(mesh, absl::StrCat("mesh '", m.name, "' of model '", key, "'")));
  if (mesh.uv1.size() != mesh.positions.size() || mesh.uv1.empty()) {
    return Bad("model", key,
               absl::StrCat("mesh '", m.name, "' has no TEXCOORD_1 (lightmap UV) to bake into"));
  }
  if (!Finite(m.world)) return Bad("model", key, "world transform not finite");
  if (m.lightmap_size < 0 || m.lightmap_size > BakeSettings::kMaxSizeLimit) {
    return Bad("model", key,
               absl::StrCat("lightmap_size must be in [0, ", BakeSettings::kMaxSizeLimit, "], got ",
                            m.lightmap_size));
  }
  if (!Finite(m.texel_density) || m.texel_density < 0) {
    return Bad("model", key, "texel_density must be finite and >= 0");
  }
  RETURN_IF_ERROR(ValidateModelMaterials(input, m, mesh));
  const int samples = LightmapSizeFor(m, mesh, input.settings) * input.settings.supersample;
  if (samples > kMaxSamplesPerSide) {
    return Bad("model", key,
               absl::StrCat("lightmap size x supersample = ", samples, " samples per side exceeds ",
                            kMaxSamplesPerSide, " (lower --supersample or the lightmap size)"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status ValidateBakeSettings(const BakeSettings& s) {
  auto bad = [](absl::string_view what) {
    return absl::InvalidArgumentError(absl::StrCat("bake settings: ", what));
  };
  if (!Finite(s.texel_density) || s.texel_density <= 0) {
    return bad(absl::StrCat("texel_density must be finite and > 0, got ", s.texel_density));
  }
  if (s.resolution < 0 || s.resolution > BakeSettings::kMaxSizeLimit) {
    return bad(absl::StrCat("resolution must be in [0, ", BakeSettings::kMaxSizeLimit, "], got ",
                            s.resolution));
  }
  if (s.min_size < 1 || s.max_size > BakeSettings::kMaxSizeLimit || s.min_size > s.max_size) {
    return bad(absl::StrCat("need 1 <= min_size <= max_size <= ", BakeSettings::kMaxSizeLimit,
                            ", got min_size ", s.min_size, ", max_size ", s.max_size));
  }
  if (s.supersample < 1 || s.supersample > 8) {
    return bad(absl::StrCat("supersample must be in [1, 8], got ", s.supersample));
  }
  if (s.bounces < 0) return bad(absl::StrCat("bounces must be >= 0, got ", s.bounces));
  if (!(s.indirect_resolution_scale > 0.0f && s.indirect_resolution_scale <= 1.0f)) {
    return bad(absl::StrCat("indirect_resolution_scale must be in (0, 1], got ",
                            s.indirect_resolution_scale));
  }
  if (s.sun_shadow_cache_bytes < (int64_t{1} << 20)) {
    return bad(
        absl::StrCat("sun_shadow_cache_bytes must be >= 1 MiB, got ", s.sun_shadow_cache_bytes));
  }
  if (!(Finite(s.tile_size) && s.tile_size >= 0)) {
    return bad(
        absl::StrCat("tile_size must be finite and >= 0 (m; 0 = automatic), got ", s.tile_size));
  }
  if (!(Finite(s.tile_margin) && s.tile_margin >= 0)) {
    return bad(absl::StrCat("tile_margin must be finite and >= 0 (m), got ", s.tile_margin));
  }
  if (s.memory_budget_bytes < 0) {
    return bad(absl::StrCat("memory_budget_bytes must be >= 0 (0 = from the machine), got ",
                            s.memory_budget_bytes));
  }
  return absl::OkStatus();
}

absl::Status ValidateBakeInput(const BakeInput& input) {
  RETURN_IF_ERROR(ValidateBakeSettings(input.settings));
  for (const auto& [id, material] : input.scene.materials) {
    RETURN_IF_ERROR(ValidateMaterial(input, id, material));
  }
  for (const auto& [id, light] : input.scene.lights) RETURN_IF_ERROR(ValidateLight(id, light));
  for (const auto& [id, model] : input.scene.models) {
    RETURN_IF_ERROR(ValidateModel(input, id, model));
  }
  if (!Finite(input.scene.environment.sky_radiance)) {
    return absl::InvalidArgumentError("environment: sky_radiance not finite");
  }
  return absl::OkStatus();
}

}  // namespace cloudgi
