#include "server/bake/chunks.h"

#include <algorithm>

namespace cloudgi {
namespace {

// A polygon corner: its UV and world position (world is affine in UV within one triangle, so
// clipping interpolates both alike).
struct Corner {
  glm::dvec2 uv;
  glm::dvec3 world;
};

// Sutherland-Hodgman against one half-plane: keeps corners with sign * (uv[axis] - edge) >= 0.
std::vector<Corner> ClipAgainst(const std::vector<Corner>& poly, int axis, double edge,
                                double sign) {
  std::vector<Corner> out;
  for (size_t i = 0; i < poly.size(); ++i) {
    const Corner& a = poly[i];
    const Corner& b = poly[(i + 1) % poly.size()];
    const double da = sign * (a.uv[axis] - edge), db = sign * (b.uv[axis] - edge);
    if (da >= 0) out.push_back(a);
    if ((da >= 0) != (db >= 0)) {
      const double t = da / (da - db);
      out.push_back({a.uv + t * (b.uv - a.uv), a.world + t * (b.world - a.world)});
    }
  }
  return out;
}

}  // namespace

std::vector<SampleChunk> SampleChunks(int samples, int factor, int limit) {
  const int side = std::max(1, limit / factor) * factor;
  std::vector<SampleChunk> chunks;
  for (int y = 0; y < samples; y += side) {
    for (int x = 0; x < samples; x += side) {
      chunks.push_back({{x, y}, {std::min(side, samples - x), std::min(side, samples - y)}});
    }
  }
  return chunks;
}

std::optional<Bounds> ChunkWorldBounds(const MeshData& mesh, const glm::mat4& world,
                                       const SampleChunk& chunk, int samples) {
  const glm::dvec2 lo = glm::dvec2(chunk.origin) / static_cast<double>(samples);
  const glm::dvec2 hi = glm::dvec2(chunk.origin + chunk.size) / static_cast<double>(samples);
  std::optional<Bounds> bounds;
  for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    std::vector<Corner> poly;
    glm::dvec2 uv_lo(1e300), uv_hi(-1e300);
    for (int k = 0; k < 3; ++k) {
      const uint32_t i = mesh.indices[t + k];
      const glm::dvec2 uv(mesh.uv1[i]);
      poly.push_back({uv, glm::dvec3(world * glm::vec4(mesh.positions[i], 1.0f))});
      uv_lo = glm::min(uv_lo, uv);
      uv_hi = glm::max(uv_hi, uv);
    }
    if (uv_hi.x < lo.x || uv_lo.x > hi.x || uv_hi.y < lo.y || uv_lo.y > hi.y) continue;
    for (int axis = 0; axis < 2 && !poly.empty(); ++axis) {
      poly = ClipAgainst(poly, axis, lo[axis], 1.0);
      if (!poly.empty()) poly = ClipAgainst(poly, axis, hi[axis], -1.0);
    }
    for (const Corner& c : poly) {
      const glm::vec3 p(c.world);
      if (!bounds) bounds = Bounds{p, p};
      bounds->lo = glm::min(bounds->lo, p);
      bounds->hi = glm::max(bounds->hi, p);
    }
  }
  return bounds;
}

}  // namespace cloudgi
