// Surfels (design §4 step 4): each model's TEXCOORD_1 raster at the indirect resolution, lit by
// the direct pass, one surfel per covered texel with its world area from the CPU raster.
#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "server/bake/free_heap.h"
#include "server/bake/lights.h"
#include "server/bake/surfel_set.h"
#include "server/gpu/commands.h"

namespace cloudgi {
namespace {

constexpr float kPi = 3.14159265358979f;

// Twice the signed area of (a, b, p), from the endpoints in a canonical order so that the
// reversed edge gives exactly the negated value (shared edges agree bit for bit).
double EdgeFn(glm::dvec2 a, glm::dvec2 b, glm::dvec2 p) {
  const bool swap = b.x < a.x || (b.x == a.x && b.y < a.y);
  if (swap) std::swap(a, b);
  const double e = (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x);
  return swap ? -e : e;
}

// Centres on an edge belong to exactly one of its two directions (top-left style rule).
bool CoversEdge(double e, glm::dvec2 a, glm::dvec2 b) {
  if (e != 0) return e > 0;
  const double dy = b.y - a.y;
  return dy > 0 || (dy == 0 && b.x - a.x < 0);
}

absl::StatusOr<std::vector<glm::vec4>> Download(const gpu::Context& ctx, const gpu::Image& image) {
  std::vector<glm::vec4> texels(static_cast<size_t>(image.width()) * image.height());
  RETURN_IF_ERROR(gpu::DownloadImage(ctx, image, VK_IMAGE_LAYOUT_GENERAL,
                                     VK_PIPELINE_STAGE_2_ALL_COMMANDS_BIT, texels.data(),
                                     texels.size() * sizeof(glm::vec4)));
  return texels;
}

// Area factor of a G-buffer texel for its material: alpha for BLEND (translucency lets light
// through in proportion), the cutoff test for MASK, 1 for OPAQUE.
float AlphaFactor(const Material* material, float alpha) {
  if (material == nullptr) return 1.0f;
  switch (material->alpha_mode) {
    case AlphaMode::kBlend:
      return std::clamp(alpha, 0.0f, 1.0f);
    case AlphaMode::kMask:
      return alpha >= material->alpha_cutoff ? 1.0f : 0.0f;
    case AlphaMode::kOpaque:
      break;
  }
  return 1.0f;
}

// Rasterises `model` at (size·f)² samples (f = SurfelSupersample), lights them with the direct
// pass and makes one surfel per surfel texel with covered samples: the mean position, normal,
// albedo, emission and direct irradiance of those samples, and area = the texel's world area ×
// the covered fraction. Texels whose centre the CPU raster misses take the model's mean area per
// texel and count as opaque.
absl::StatusOr<ModelSurfels> MakeModelSurfels(const gpu::Context& ctx, const SurfelPasses& passes,
                                              const BakeInput& input, const Model& model,
                                              int size) {
  ASSIGN_OR_RETURN(const std::shared_ptr<const MeshData> held, MeshOf(input, model));
  const MeshData& mesh = *held;
  const std::string what = absl::StrCat("model '", model.id, "' (indirect surfels)");
  std::vector<const Material*> materials;
  for (const std::string& id : model.material_ids) {
    materials.push_back(id.empty() ? nullptr : &input.scene.materials.at(id));
  }
  const int f = SurfelSupersample(size);
  const uint32_t n = static_cast<uint32_t>(size), m = n * static_cast<uint32_t>(f);
  ASSIGN_OR_RETURN(GBuffer gbuffer, GBuffer::Create(ctx, m, m));
  gbuffer.supersample = f;
  RETURN_IF_ERROR(
      passes.gbuffer.Run(ctx, model, mesh, materials, input.textures, passes.textures, gbuffer));
  ASSIGN_OR_RETURN(gpu::Image radiance, gpu::Image::Create(ctx, m, m, GBuffer::kFormat,
                                                           VK_IMAGE_USAGE_STORAGE_BIT |
                                                               VK_IMAGE_USAGE_TRANSFER_SRC_BIT));
  std::vector<std::string> light_ids;
  const std::vector<GpuLight> lights =
      LightsFor(input.scene, WorldBounds(mesh.positions, model.world), &light_ids);
  std::vector<gpu::Image> mask_images;
  std::map<std::string, const gpu::Image*> masks;
  if (passes.sun_masks) RETURN_IF_ERROR(passes.sun_masks(model, gbuffer, &mask_images, &masks));
  RETURN_IF_ERROR(
      passes.direct.Run(ctx, what, gbuffer, lights, light_ids, &passes.shadows, masks, radiance));
  ASSIGN_OR_RETURN(const std::vector<glm::vec4> pos, Download(ctx, gbuffer.position));
  ASSIGN_OR_RETURN(const std::vector<glm::vec4> nrm, Download(ctx, gbuffer.normal));
  ASSIGN_OR_RETURN(const std::vector<glm::vec4> alb, Download(ctx, gbuffer.albedo));
  ASSIGN_OR_RETURN(const std::vector<glm::vec4> emi, Download(ctx, gbuffer.emission));
  ASSIGN_OR_RETURN(const std::vector<glm::vec4> dir, Download(ctx, radiance));

  const std::vector<TexelArea> areas = RasteriseTexelAreas(mesh, model.world, size);
  double covered_area = 0;
  int covered = 0;
  for (const TexelArea& t : areas) {
    if (t.primitive >= 0) covered_area += t.area, ++covered;
  }
  const float mean_area = covered > 0 ? static_cast<float>(covered_area / covered) : 0.0f;
  ModelSurfels out;
  for (uint32_t ty = 0; ty < n; ++ty) {
    for (uint32_t tx = 0; tx < n; ++tx) {
      glm::dvec3 p(0.0), nr(0.0), a(0.0), e(0.0), d(0.0);
      double alpha = 0;
      int samples = 0;
      for (uint32_t y = ty * f; y < (ty + 1) * f; ++y) {
        for (uint32_t x = tx * f; x < (tx + 1) * f; ++x) {
          const size_t i = static_cast<size_t>(y) * m + x;
          if (!(pos[i].w > 0) || !(glm::length(glm::vec3(nrm[i])) > 0.5f)) continue;
          p += glm::dvec3(pos[i]), nr += glm::dvec3(nrm[i]), a += glm::dvec3(alb[i]);
          e += glm::dvec3(emi[i]), d += glm::dvec3(dir[i]), alpha += alb[i].a;
          ++samples;
        }
      }
      const double len = glm::length(nr);
      if (samples == 0 || !(len > 1e-6)) continue;
      const double k = 1.0 / samples;
      const TexelArea& t = areas[static_cast<size_t>(ty) * n + tx];
      const Material* material = t.primitive >= 0 ? materials[t.primitive] : nullptr;
      const float area = (t.primitive >= 0 ? t.area : mean_area) * static_cast<float>(samples) /
                         static_cast<float>(f * f) *
                         AlphaFactor(material, static_cast<float>(alpha * k));
      if (!(area > 0)) continue;
      Surfel s;
      s.position = glm::vec3(p * k);
      s.normal = glm::vec3(nr / len);
      s.area = area;
      s.albedo = glm::vec3(a * k);
      s.emission = kPi * glm::vec3(e * k);  // radiance (cd/m²) -> exitance (lm/m²)
      out.surfels.push_back(s);
      out.direct.push_back(kPi * glm::vec3(d * k));  // the pass writes E/π
      out.coarse.push_back(tx % 2 == 0 && ty % 2 == 0);
    }
  }
  return out;
}

}  // namespace

// Bounds of the surfel positions, padded so none sits on the quantisation cube's far faces.
Bounds SurfelBounds(const std::vector<Surfel>& surfels, const std::vector<Surfel>* more) {
  Bounds b{surfels.front().position, surfels.front().position};
  for (const std::vector<Surfel>* set : {&surfels, more}) {
    if (!set) continue;
    for (const Surfel& s : *set) {
      b.lo = glm::min(b.lo, s.position);
      b.hi = glm::max(b.hi, s.position);
    }
  }
  const glm::vec3 pad(1e-3f * std::max(1e-3f, glm::length(b.hi - b.lo)));
  return {b.lo - pad, b.hi + pad};
}

int IndirectSizeFor(int lightmap_size, const BakeSettings& settings, float scale) {
  const int full = std::max(
      4, static_cast<int>(std::lround(lightmap_size * settings.indirect_resolution_scale)));
  return scale == 1.0f ? full
                       : std::max(std::min(full, 4), static_cast<int>(std::lround(full * scale)));
}

int SurfelSupersample(int size) {
  return std::clamp(BakeSettings::kChunkSamples / std::max(1, size), 1, 4);
}

std::vector<TexelArea> RasteriseTexelAreas(const MeshData& mesh, const glm::mat4& world, int size) {
  std::vector<TexelArea> texels(static_cast<size_t>(size) * size);
  if (mesh.uv1.empty() || size <= 0) return texels;
  const double texel_uv_area = 1.0 / (static_cast<double>(size) * size);
  for (size_t p = 0; p < mesh.primitives.size(); ++p) {
    const MeshPrimitiveRange& range = mesh.primitives[p];
    for (uint32_t i = range.first_index; i + 2 < range.first_index + range.index_count; i += 3) {
      glm::dvec2 v[3];
      glm::dvec3 w[3];
      for (int k = 0; k < 3; ++k) {
        const uint32_t index = mesh.indices[i + k];
        v[k] = glm::dvec2(mesh.uv1[index]) * static_cast<double>(size);
        w[k] = glm::dvec3(world * glm::vec4(mesh.positions[index], 1.0f));
      }
      double area2 = EdgeFn(v[0], v[1], v[2]);
      if (!(area2 != 0) || !std::isfinite(area2)) continue;  // degenerate in UV: no texels
      if (area2 < 0) std::swap(v[1], v[2]), area2 = -area2;  // counter-clockwise from here on
      const double uv_area = 0.5 * area2 * texel_uv_area;    // in units of the unit square
      const double world_area = 0.5 * glm::length(glm::cross(w[1] - w[0], w[2] - w[0]));
      const float texel_area = static_cast<float>(world_area / uv_area * texel_uv_area);
      const glm::dvec2 lo = glm::min(v[0], glm::min(v[1], v[2]));
      const glm::dvec2 hi = glm::max(v[0], glm::max(v[1], v[2]));
      const int x0 = std::max(0, static_cast<int>(std::floor(lo.x - 0.5)));
      const int y0 = std::max(0, static_cast<int>(std::floor(lo.y - 0.5)));
      const int x1 = std::min(size - 1, static_cast<int>(std::ceil(hi.x - 0.5)));
      const int y1 = std::min(size - 1, static_cast<int>(std::ceil(hi.y - 0.5)));
      for (int y = y0; y <= y1; ++y) {
        for (int x = x0; x <= x1; ++x) {
          const glm::dvec2 c(x + 0.5, y + 0.5);
          if (!CoversEdge(EdgeFn(v[0], v[1], c), v[0], v[1]) ||
              !CoversEdge(EdgeFn(v[1], v[2], c), v[1], v[2]) ||
              !CoversEdge(EdgeFn(v[2], v[0], c), v[2], v[0])) {
            continue;
          }
          TexelArea& t = texels[static_cast<size_t>(y) * size + x];
          if (t.primitive < 0) t = {texel_area, static_cast<int32_t>(p)};  // first one wins
        }
      }
    }
  }
  return texels;
}

// Surfels of the models `which` (scene-order indices; empty = all) on rasters of `scale` × each
// model's indirect raster side (never below 4, nor above that side).
absl::StatusOr<SurfelSet> MakeSurfelSet(const gpu::Context& ctx, const SurfelPasses& passes,
                                        const BakeInput& input,
                                        const std::vector<int>& lightmap_sizes,
                                        const std::vector<size_t>& which, float scale,
                                        SurfelCache* cache) {
  std::vector<const Model*> models;
  for (const auto& [id, model] : input.scene.models) models.push_back(&model);
  std::vector<size_t> order = which;
  if (order.empty()) {
    for (size_t i = 0; i < models.size(); ++i) order.push_back(i);
  }
  SurfelSet set;
  for (const size_t index : order) {
    const int size = IndirectSizeFor(lightmap_sizes.at(index), input.settings, scale);
    const ModelSurfels* cached = nullptr;
    if (cache) {
      ASSIGN_OR_RETURN(cached, cache->Find(index));
    }
    if (!cached) {
      ReturnFreeHeapIfGrown(cache != nullptr);  // a cache: a tile's surfels
      ASSIGN_OR_RETURN(ModelSurfels made,
                       MakeModelSurfels(ctx, passes, input, *models[index], size));
      if (!cache) {
        set.Append(made, index);
        continue;
      }
      cached = &cache->Put(index, std::move(made));
    }
    set.Append(*cached, index);
  }
  return set;
}

}  // namespace cloudgi
