// Scenes for the seam tests: patches (parallelograms on their own UV rectangles), a quad split
// into two UV islands, a cube with one island per face and a cylinder with one UV seam.
#ifndef CLOUDGI_TESTS_BAKE_SEAM_SCENES_H_
#define CLOUDGI_TESTS_BAKE_SEAM_SCENES_H_

#include <gtest/gtest.h>

#include <cmath>
#include <glm/glm.hpp>
#include <vector>

#include "common/mesh_blob.h"
#include "server/bake/seams.h"

namespace cloudgi::testing {

// FindSeams of an input whose meshes are all in memory: it cannot fail.
inline std::vector<SeamEdge> SeamsOf(const BakeInput& in, const SeamOptions& options = {}) {
  absl::StatusOr<std::vector<SeamEdge>> seams = FindSeams(in, options);
  EXPECT_TRUE(seams.ok()) << seams.status();
  return seams.ok() ? *std::move(seams) : std::vector<SeamEdge>();
}

// A parallelogram patch: world = origin + s * du + t * dv for s, t in [0, 1], mapped to the UV
// rectangle uv_s0..uv_s1 (s) x uv_t0..uv_t1 (t); normal cross(dv, du) (counter-clockwise).
struct Patch {
  glm::vec3 origin, du, dv;
  glm::vec2 uv_lo, uv_hi;  // UV at s = t = 0 and at s = t = 1
  glm::vec3 Normal() const { return glm::normalize(glm::cross(dv, du)); }
  glm::vec3 World(float s, float t) const { return origin + s * du + t * dv; }
  // The world point a texel centre maps to, clamped to the patch (what the gutter does).
  glm::vec3 ClampedWorld(glm::vec2 uv) const {
    const glm::vec2 st = glm::clamp((uv - uv_lo) / (uv_hi - uv_lo), 0.0f, 1.0f);
    return World(st.x, st.y);
  }
  float UvDistance(glm::vec2 uv) const {
    const glm::vec2 lo = glm::min(uv_lo, uv_hi), hi = glm::max(uv_lo, uv_hi);
    return glm::length(uv - glm::clamp(uv, lo, hi));
  }
};

inline void AddPatch(MeshData& m, const Patch& p) {
  const uint32_t base = static_cast<uint32_t>(m.positions.size());
  const glm::vec2 st[4] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  for (const glm::vec2& c : st) {
    m.positions.push_back(p.World(c.x, c.y));
    m.normals.push_back(p.Normal());
    m.uv1.push_back(p.uv_lo + c * (p.uv_hi - p.uv_lo));
  }
  for (uint32_t i : {0u, 2u, 1u, 0u, 3u, 2u}) m.indices.push_back(base + i);
  m.primitives = {{0, static_cast<uint32_t>(m.indices.size())}};
}

inline MeshData MeshOf(const std::vector<Patch>& patches) {
  MeshData m;
  for (const Patch& p : patches) AddPatch(m, p);
  return m;
}

// A 10 m floor in y = 0: its left half (x < 0) on one island, its right half on another,
// rotated by 180 degrees, so the shared edge x = 0 is at u = 0.45 on one side and u = 0.95 on
// the other.
inline std::vector<Patch> SplitQuadPatches() {
  return {{{-5, 0, -5}, {5, 0, 0}, {0, 0, 10}, {0.05f, 0.05f}, {0.45f, 0.95f}},
          {{0, 0, -5}, {5, 0, 0}, {0, 0, 10}, {0.95f, 0.95f}, {0.55f, 0.05f}}};
}

// A cube of side 2 centred on (0, 1, 0), each face its own island in a 3 x 2 grid of cells.
inline std::vector<Patch> CubePatches() {
  const glm::vec3 normals[6] = {{1, 0, 0},  {-1, 0, 0}, {0, 1, 0},
                                {0, -1, 0}, {0, 0, 1},  {0, 0, -1}};
  std::vector<Patch> patches;
  for (int f = 0; f < 6; ++f) {
    const glm::vec3 n = normals[f];
    const glm::vec3 du = std::abs(n.y) > 0.5f ? glm::vec3(1, 0, 0) : glm::vec3(0, 1, 0);
    const glm::vec3 dv = glm::cross(du, n);
    const glm::vec2 cell(static_cast<float>(f % 3) / 3.0f, static_cast<float>(f / 3) / 2.0f);
    patches.push_back({glm::vec3(0, 1, 0) + n - du - dv, 2.0f * du, 2.0f * dv,
                       cell + glm::vec2(0.03f), cell + glm::vec2(1.0f / 3, 0.5f) - 0.03f});
  }
  return patches;
}

// Radius 1, height 2, `segments` sides with smooth radial normals; u runs around (0.05..0.95),
// so the column at angle 0 is cut: u = 0.05 on one side, u = 0.95 on the other.
inline MeshData Cylinder(int segments) {
  MeshData m;
  for (int i = 0; i <= segments; ++i) {
    const float a = 2.0f * 3.14159265358979f * static_cast<float>(i) / static_cast<float>(segments);
    const glm::vec3 n(std::cos(a), 0, std::sin(a));
    for (int j = 0; j < 2; ++j) {
      m.positions.push_back(n + glm::vec3(0, 2.0f * static_cast<float>(j), 0));
      m.normals.push_back(n);
      m.uv1.push_back({0.05f + 0.9f * static_cast<float>(i) / static_cast<float>(segments),
                       0.95f - 0.9f * static_cast<float>(j)});
    }
  }
  for (uint32_t i = 0; i < static_cast<uint32_t>(segments); ++i) {
    const uint32_t b0 = 2 * i, t0 = 2 * i + 1, b1 = 2 * i + 2, t1 = 2 * i + 3;
    for (uint32_t v : {b0, t1, b1, b0, t0, t1}) m.indices.push_back(v);  // outward facing
  }
  m.primitives = {{0, static_cast<uint32_t>(m.indices.size())}};
  return m;
}

}  // namespace cloudgi::testing

#endif  // CLOUDGI_TESTS_BAKE_SEAM_SCENES_H_
