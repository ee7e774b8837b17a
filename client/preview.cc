#include "client/preview.h"

#include <algorithm>
#include <cmath>
#include <glm/gtc/matrix_transform.hpp>
#include <limits>

#include "absl/strings/str_cat.h"
#include "client/raster.h"
#include "common/image_io.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {

struct View {
  glm::mat4 view_proj{1.0f};
  int width = 0;
  int height = 0;
};

// What one primitive needs per pixel; textures are optional (null = factor only).
struct ShadeMaterial {
  glm::vec4 base{1.0f};
  const Image8* base_tex = nullptr;
  int base_tc = 0;
  glm::vec3 emission{0.0f};  // factor x strength
  const Image8* emissive_tex = nullptr;
  int emissive_tc = 0;
  bool mask = false;
  float cutoff = 0.5f;
};

float SrgbToLinear(float c) {
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

// Nearest texel with repeat wrapping (glTF's default sampler); rgb decoded from sRGB.
glm::vec4 SampleTexture(const Image8& img, glm::vec2 uv) {
  const auto wrap = [](float t, int n) {
    const int i = static_cast<int>(std::floor(t * n));
    return ((i % n) + n) % n;
  };
  const size_t idx =
      (static_cast<size_t>(wrap(uv.y, img.height)) * img.width + wrap(uv.x, img.width)) * 4;
  return {SrgbToLinear(img.rgba[idx] / 255.0f), SrgbToLinear(img.rgba[idx + 1] / 255.0f),
          SrgbToLinear(img.rgba[idx + 2] / 255.0f), img.rgba[idx + 3] / 255.0f};
}

void SceneBounds(const ImportedScene& s, glm::vec3& lo, glm::vec3& hi) {
  lo = glm::vec3(std::numeric_limits<float>::max());
  hi = -lo;
  for (const auto& [id, model] : s.scene.models) {
    auto mesh = s.meshes.find(model.mesh.hash);
    if (mesh == s.meshes.end()) continue;
    for (const glm::vec3& p : mesh->second.positions) {
      const glm::vec3 w(model.world * glm::vec4(p, 1.0f));
      lo = glm::min(lo, w);
      hi = glm::max(hi, w);
    }
  }
  if (lo.x > hi.x) lo = hi = glm::vec3(0.0f);
}

View ChooseView(const ImportedScene& s, const PreviewOptions& o) {
  View v;
  v.width = std::clamp(o.width, 16, 4096);
  v.height = std::clamp(o.height, 16, 4096);
  if (!s.cameras.empty()) {
    const ImportedCamera& cam = s.cameras.front();
    if (cam.aspect > 0)
      v.height = std::clamp(static_cast<int>(std::lround(v.width / cam.aspect)), 16, 4096);
    const float aspect = static_cast<float>(v.width) / v.height;
    glm::mat4 proj;
    if (!cam.perspective) {
      proj = glm::ortho(-cam.xmag, cam.xmag, -cam.ymag, cam.ymag, cam.znear, cam.zfar);
    } else if (cam.zfar > cam.znear) {
      proj = glm::perspective(cam.yfov, aspect, cam.znear, cam.zfar);
    } else {
      proj = glm::infinitePerspective(cam.yfov, aspect, cam.znear);  // glTF: zfar undefined
    }
    v.view_proj = proj * glm::inverse(cam.world);
    return v;
  }
  // Default: look at the bounds' centre from the front-right-above, far enough back that the
  // bounding sphere fits the vertical field of view.
  glm::vec3 lo, hi;
  SceneBounds(s, lo, hi);
  const glm::vec3 centre = 0.5f * (lo + hi);
  const float radius = std::max(0.5f * glm::length(hi - lo), 1e-3f);
  constexpr float kFov = 0.8f;
  const float dist = radius / std::sin(0.5f * kFov) * 1.05f;
  const glm::vec3 eye = centre + glm::normalize(glm::vec3(0.6f, 0.5f, 1.0f)) * dist;
  const float aspect = static_cast<float>(v.width) / v.height;
  v.view_proj = glm::perspective(kFov, aspect, dist * 1e-3f, dist + 2.0f * radius) *
                glm::lookAt(eye, centre, glm::vec3(0, 1, 0));
  return v;
}

absl::StatusOr<ShadeMaterial> ResolveMaterial(const ImportedScene& s, const std::string& id,
                                              std::map<std::string, Image8>& textures) {
  ShadeMaterial out;
  if (id.empty()) return out;  // glTF default material: white, no emission
  auto it = s.scene.materials.find(id);
  if (it == s.scene.materials.end()) {
    return absl::InvalidArgumentError(absl::StrCat("preview: unknown material '", id, "'"));
  }
  const Material& m = it->second;
  const auto texture = [&](const Digest& d, const Image8*& slot) -> absl::Status {
    if (d.empty()) return absl::OkStatus();
    if (textures.count(d.hash) == 0) {
      auto blob = s.blobs.find(d.hash);
      if (blob == s.blobs.end()) {
        return absl::InvalidArgumentError(
            absl::StrCat("preview: material '", id, "': texture ", d.hash, " not loaded"));
      }
      ASSIGN_OR_RETURN(textures[d.hash],
                       DecodeTexture(blob->second, absl::StrCat("material '", id, "' texture")));
    }
    slot = &textures[d.hash];
    return absl::OkStatus();
  };
  out.base = m.base_color_factor;
  out.base_tc = m.base_color_texcoord;
  RETURN_IF_ERROR(texture(m.base_color_texture, out.base_tex));
  out.emission = m.emissive_factor * m.emissive_strength;
  out.emissive_tc = m.emissive_texcoord;
  RETURN_IF_ERROR(texture(m.emissive_texture, out.emissive_tex));
  out.mask = m.alpha_mode == AlphaMode::kMask;
  out.cutoff = m.alpha_cutoff;
  return out;
}

std::optional<glm::vec3> Shade(const ShadeMaterial& m, const Lightmap* lm, const glm::vec4& var) {
  const glm::vec2 uv0(var.x, var.y), uv1(var.z, var.w);
  glm::vec4 base = m.base;
  if (m.base_tex) base *= SampleTexture(*m.base_tex, m.base_tc == 1 ? uv1 : uv0);
  if (m.mask && base.a < m.cutoff) return std::nullopt;
  glm::vec3 emission = m.emission;
  if (m.emissive_tex) {
    emission *= glm::vec3(SampleTexture(*m.emissive_tex, m.emissive_tc == 1 ? uv1 : uv0));
  }
  const glm::vec3 light = lm ? SampleLightmap(*lm, uv1) : glm::vec3(0.0f);
  return glm::vec3(base) * light + emission;
}

absl::Status DrawModel(const ImportedScene& s, const Model& model, const Lightmap* lm,
                       const View& view, std::map<std::string, Image8>& textures, Raster& raster) {
  auto mesh_it = s.meshes.find(model.mesh.hash);
  if (mesh_it == s.meshes.end()) {
    return absl::InvalidArgumentError(
        absl::StrCat("preview: model '", model.id, "': mesh not loaded"));
  }
  const MeshData& mesh = mesh_it->second;
  const glm::mat4 mvp = view.view_proj * model.world;
  for (size_t p = 0; p < mesh.primitives.size(); ++p) {
    const std::string mat_id = p < model.material_ids.size() ? model.material_ids[p] : "";
    ASSIGN_OR_RETURN(const ShadeMaterial mat, ResolveMaterial(s, mat_id, textures));
    const ShadeFn shade = [&](const glm::vec4& var) { return Shade(mat, lm, var); };
    const MeshPrimitiveRange& range = mesh.primitives[p];
    for (uint32_t i = range.first_index; i + 2 < range.first_index + range.index_count; i += 3) {
      ClipVertex v[3];
      for (int k = 0; k < 3; ++k) {
        const uint32_t vi = mesh.indices[i + k];
        const glm::vec2 uv0 = vi < mesh.uv0.size() ? mesh.uv0[vi] : glm::vec2(0.0f);
        const glm::vec2 uv1 = vi < mesh.uv1.size() ? mesh.uv1[vi] : glm::vec2(0.0f);
        v[k] = {mvp * glm::vec4(mesh.positions[vi], 1.0f), glm::vec4(uv0, uv1)};
      }
      raster.DrawTriangle(v[0], v[1], v[2], shade);
    }
  }
  return absl::OkStatus();
}

}  // namespace

float LinearToSrgb(float linear) {
  const float c = std::clamp(linear, 0.0f, 1.0f);
  return c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
}

uint8_t ToneMapToByte(float linear, float exposure) {
  if (!(linear > 0)) return 0;  // also NaN
  const float x = linear * exposure;
  const float mapped = std::isinf(x) ? 1.0f : x / (1.0f + x);
  return static_cast<uint8_t>(std::lround(LinearToSrgb(mapped) * 255.0f));
}

float ExposureForMean(float mean_luminance) {
  return mean_luminance > 0 && std::isfinite(mean_luminance) ? 0.5f / mean_luminance : 1.0f;
}

float MeanLightmapLuminance(const std::map<std::string, Lightmap>& lightmaps) {
  double sum = 0;
  int64_t count = 0;
  for (const auto& [id, lm] : lightmaps) {
    for (int y = 0; y < lm.height; ++y) {
      for (int x = 0; x < lm.width; ++x) {
        const glm::vec3 c = lm.At(x, y);
        sum += 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b;
      }
    }
    count += int64_t{lm.width} * lm.height;
  }
  return count > 0 ? static_cast<float>(sum / count) : 0.0f;
}

glm::vec3 SampleLightmap(const Lightmap& lm, glm::vec2 uv) {
  if (lm.width <= 0 || lm.height <= 0) return glm::vec3(0.0f);
  const float fx = std::clamp(uv.x * lm.width - 0.5f, 0.0f, lm.width - 1.0f);
  const float fy = std::clamp(uv.y * lm.height - 0.5f, 0.0f, lm.height - 1.0f);
  if (!std::isfinite(fx) || !std::isfinite(fy)) return glm::vec3(0.0f);
  const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
  const int x1 = std::min(x0 + 1, lm.width - 1), y1 = std::min(y0 + 1, lm.height - 1);
  const float tx = fx - x0, ty = fy - y0;
  const glm::vec3 top = glm::mix(lm.At(x0, y0), lm.At(x1, y0), tx);
  const glm::vec3 bottom = glm::mix(lm.At(x0, y1), lm.At(x1, y1), tx);
  return glm::mix(top, bottom, ty);
}

absl::StatusOr<PreviewImage> RenderPreview(const ImportedScene& scene,
                                           const std::map<std::string, Lightmap>& lightmaps,
                                           const PreviewOptions& options) {
  const View view = ChooseView(scene, options);
  Raster raster(view.width, view.height, scene.scene.environment.sky_radiance);
  std::map<std::string, Image8> textures;  // decoded once per digest
  for (const auto& [id, model] : scene.scene.models) {
    auto lm = lightmaps.find(id);
    RETURN_IF_ERROR(DrawModel(scene, model, lm == lightmaps.end() ? nullptr : &lm->second, view,
                              textures, raster));
  }
  const float exposure = ExposureForMean(MeanLightmapLuminance(lightmaps));
  PreviewImage img{view.width, view.height, {}};
  img.rgb.reserve(static_cast<size_t>(img.width) * img.height * 3);
  for (int y = 0; y < img.height; ++y) {
    for (int x = 0; x < img.width; ++x) {
      const glm::vec3& c = raster.Pixel(x, y);
      for (int k = 0; k < 3; ++k) img.rgb.push_back(ToneMapToByte(c[k], exposure));
    }
  }
  return img;
}

}  // namespace cloudgi
