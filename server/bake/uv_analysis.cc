#include "server/bake/uv_analysis.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {

struct Vec2d {
  double x, y;
};

// Edge function of p against the directed edge a->b, computed from the endpoints in a canonical
// order so that the edge b->a gives exactly the negated value (shared edges agree bit for bit).
double Edge(Vec2d a, Vec2d b, Vec2d p) {
  const bool swap = b.x < a.x || (b.x == a.x && b.y < a.y);
  if (swap) std::swap(a, b);
  const double e = (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x);
  return swap ? -e : e;
}

// Of the two directions of an edge exactly one owns the centres lying on it.
bool OwnsEdge(Vec2d a, Vec2d b) {
  const double dy = b.y - a.y, dx = b.x - a.x;
  return dy > 0 || (dy == 0 && dx < 0);
}

bool Inside(double e, Vec2d a, Vec2d b) { return e > 0 || (e == 0 && OwnsEdge(a, b)); }

}  // namespace

double WorldArea(const MeshData& mesh, const glm::mat4& world) {
  double area = 0;
  for (size_t i = 0; i + 2 < mesh.indices.size(); i += 3) {
    const glm::dvec3 a = glm::dvec3(world * glm::vec4(mesh.positions[mesh.indices[i]], 1.0f));
    const glm::dvec3 b = glm::dvec3(world * glm::vec4(mesh.positions[mesh.indices[i + 1]], 1.0f));
    const glm::dvec3 c = glm::dvec3(world * glm::vec4(mesh.positions[mesh.indices[i + 2]], 1.0f));
    area += 0.5 * glm::length(glm::cross(b - a, c - a));
  }
  return area;
}

double UvArea(const MeshData& mesh) {
  if (mesh.uv1.empty()) return 0;
  double area = 0;
  for (size_t i = 0; i + 2 < mesh.indices.size(); i += 3) {
    const glm::dvec2 a = mesh.uv1[mesh.indices[i]];
    const glm::dvec2 b = mesh.uv1[mesh.indices[i + 1]];
    const glm::dvec2 c = mesh.uv1[mesh.indices[i + 2]];
    area += 0.5 * std::abs((b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x));
  }
  return area;
}

double LightmapDensity(const Model& model, const MeshData& mesh, int size, double fallback) {
  const double area = WorldArea(mesh, model.world);
  const double utilisation = std::min(1.0, UvArea(mesh));
  if (!(area > 0) || !(utilisation > 0) || !std::isfinite(area)) return fallback;
  return size / std::sqrt(area / utilisation);
}

UvOverlap FindUvOverlap(const MeshData& mesh, int size) {
  UvOverlap result;
  if (mesh.uv1.empty() || size <= 0) return result;
  // owner[texel] = first triangle covering it + 1 (0 = none); counted marks reported texels.
  std::vector<uint32_t> owner(static_cast<size_t>(size) * size, 0);
  std::vector<bool> counted(owner.size(), false);
  const uint32_t triangles = static_cast<uint32_t>(mesh.indices.size() / 3);
  for (uint32_t t = 0; t < triangles; ++t) {
    Vec2d v[3];
    for (int k = 0; k < 3; ++k) {
      const glm::vec2 uv = mesh.uv1[mesh.indices[3 * t + k]];
      v[k] = {static_cast<double>(uv.x) * size, static_cast<double>(uv.y) * size};
    }
    const double area2 = Edge(v[0], v[1], v[2]);
    if (!(area2 != 0) || !std::isfinite(area2)) continue;  // degenerate covers nothing
    if (area2 < 0) std::swap(v[1], v[2]);
    const double lo_x = std::min({v[0].x, v[1].x, v[2].x}),
                 hi_x = std::max({v[0].x, v[1].x, v[2].x});
    const double lo_y = std::min({v[0].y, v[1].y, v[2].y}),
                 hi_y = std::max({v[0].y, v[1].y, v[2].y});
    const int x0 = std::max(0, static_cast<int>(std::ceil(lo_x - 0.5)));
    const int x1 = std::min(size - 1, static_cast<int>(std::floor(hi_x - 0.5)));
    const int y0 = std::max(0, static_cast<int>(std::ceil(lo_y - 0.5)));
    const int y1 = std::min(size - 1, static_cast<int>(std::floor(hi_y - 0.5)));
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const Vec2d p{x + 0.5, y + 0.5};
        if (!Inside(Edge(v[0], v[1], p), v[0], v[1]) || !Inside(Edge(v[1], v[2], p), v[1], v[2]) ||
            !Inside(Edge(v[2], v[0], p), v[2], v[0])) {
          continue;
        }
        const size_t i = static_cast<size_t>(y) * size + x;
        if (owner[i] == 0) {
          owner[i] = t + 1;
        } else if (!counted[i]) {
          if (result.texels == 0) result = {0, owner[i] - 1, t};
          counted[i] = true;
          ++result.texels;
        }
      }
    }
  }
  return result;
}

std::string OverlapMessage(const Model& model, const UvOverlap& overlap) {
  if (overlap.texels == 0) return "";
  const std::string mesh_name = model.name.empty() ? model.id : model.name;
  return absl::StrCat("model '", model.id, "' mesh '", mesh_name, "': ", overlap.texels,
                      " texels covered by overlapping TEXCOORD_1 triangles (e.g. triangles ",
                      overlap.first_triangle, " and ", overlap.second_triangle, ")");
}

absl::Status RefuseOverlappingUvs(const BakeInput& input) {
  std::vector<std::string> problems;
  for (const auto& [id, model] : input.scene.models) {
    ASSIGN_OR_RETURN(const std::shared_ptr<const MeshData> held, MeshOf(input, model));
    const MeshData& mesh = *held;
    const int size = LightmapSizeFor(model, mesh, input.settings);
    std::string message = OverlapMessage(model, FindUvOverlap(mesh, size));
    if (!message.empty()) problems.push_back(std::move(message));
  }
  if (problems.empty()) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat("lightmap UVs overlap, not baked (give every texel one owner in TEXCOORD_1): ",
                   absl::StrJoin(problems, "; ")));
}

std::vector<BakeWarning> CheckLightmapUvs(const Model& model, const MeshData& mesh) {
  std::vector<BakeWarning> warnings;
  const std::string mesh_name = model.name.empty() ? model.id : model.name;
  int64_t outside = 0;
  uint32_t example = 0;
  for (uint32_t index : mesh.indices) {
    const glm::vec2 uv = mesh.uv1[index];
    if (uv.x < 0 || uv.x > 1 || uv.y < 0 || uv.y > 1) {
      if (outside++ == 0) example = index;
    }
  }
  if (outside > 0) {
    const glm::vec2 uv = mesh.uv1[example];
    warnings.push_back({model.id, absl::StrCat("mesh '", mesh_name, "': ", outside,
                                               " triangle corners have TEXCOORD_1 outside [0,1] "
                                               "(e.g. vertex ",
                                               example, " at (", uv.x, ", ", uv.y,
                                               ")); those parts are not baked")});
  }
  return warnings;
}

int LightmapSizeFor(const Model& model, const MeshData& mesh, const BakeSettings& settings) {
  if (settings.resolution > 0) return settings.resolution;
  if (model.lightmap_size > 0) return model.lightmap_size;
  const double density =
      model.texel_density > 0 ? model.texel_density : static_cast<double>(settings.texel_density);
  const double area = WorldArea(mesh, model.world);
  const double utilisation = std::min(1.0, UvArea(mesh));
  double size = settings.min_size;
  if (area > 0 && utilisation > 0 && std::isfinite(area) && density > 0) {
    size = std::ceil(std::sqrt(area / utilisation) * density);
  }
  size = std::min(size, static_cast<double>(BakeSettings::kMaxSizeLimit));  // before the int cast
  const int rounded = (static_cast<int>(size) + 3) / 4 * 4;
  return std::max(settings.min_size, std::min(rounded, settings.max_size));
}

}  // namespace cloudgi
