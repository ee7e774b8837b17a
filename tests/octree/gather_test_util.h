// Surfel scenes for the gather tests: closed boxes, quads and disks with analytic answers.
#ifndef CLOUDGI_TESTS_OCTREE_GATHER_TEST_UTIL_H_
#define CLOUDGI_TESTS_OCTREE_GATHER_TEST_UTIL_H_

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "server/bake/octree/gather.h"

namespace cloudgi {

// A quad of n × n surfels centred at `centre`, spanned by `u`, `v` (full edge vectors), facing
// `normal`, each of radiosity `b`.
inline void AddQuad(std::vector<Surfel>* out, const glm::vec3& centre, const glm::vec3& u,
                    const glm::vec3& v, const glm::vec3& normal, int n, const glm::vec3& b) {
  const float area = glm::length(glm::cross(u, v)) / float(n * n);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      Surfel s;
      s.position = centre + u * ((float(i) + 0.5f) / float(n) - 0.5f) +
                   v * ((float(j) + 0.5f) / float(n) - 0.5f);
      s.normal = normal;
      s.area = area;
      s.radiosity = b;
      out->push_back(s);
    }
  }
}

// The six inward-facing walls of the cube [lo, lo + side]³, n × n surfels each.
inline std::vector<Surfel> BoxRoom(const glm::vec3& lo, float side, int n, const glm::vec3& b) {
  std::vector<Surfel> out;
  const glm::vec3 c = lo + glm::vec3(0.5f * side);
  for (int axis = 0; axis < 3; ++axis) {
    const glm::vec3 e(axis == 0, axis == 1, axis == 2);
    const glm::vec3 u = glm::vec3(axis == 1, axis == 2, axis == 0) * side;
    const glm::vec3 v = glm::vec3(axis == 2, axis == 0, axis == 1) * side;
    AddQuad(&out, c - e * (0.5f * side), u, v, e, n, b);
    AddQuad(&out, c + e * (0.5f * side), u, v, -e, n, b);
  }
  return out;
}

// A disk of radius `radius` in the plane z = `z` facing −z, made of surfels on a grid of pitch
// `pitch` whose centres lie inside the circle (total area = count · pitch²).
inline std::vector<Surfel> DiskOfSurfels(float radius, float z, float pitch, const glm::vec3& b,
                                         float* total_area) {
  std::vector<Surfel> out;
  const int n = int(std::ceil(radius / pitch));
  for (int j = -n; j < n; ++j) {
    for (int i = -n; i < n; ++i) {
      const glm::vec2 p((float(i) + 0.5f) * pitch, (float(j) + 0.5f) * pitch);
      if (glm::dot(p, p) > radius * radius) continue;
      Surfel s;
      s.position = glm::vec3(p, z);
      s.normal = glm::vec3(0, 0, -1);
      s.area = pitch * pitch;
      s.radiosity = b;
      out.push_back(s);
    }
  }
  *total_area = float(out.size()) * pitch * pitch;
  return out;
}

// A 160 m street: the ground of 80² surfels and five closed boxes (outward walls of varied
// radiosity) on it.
inline std::vector<Surfel> Street() {
  std::vector<Surfel> s;
  AddQuad(&s, glm::vec3(0.0f), glm::vec3(160, 0, 0), glm::vec3(0, 0, 160), glm::vec3(0, 1, 0), 80,
          glm::vec3(0.3f, 0.25f, 0.2f));
  const glm::vec3 lows[] = {{30, 0, -8}, {-45, 0, 20}, {10, 0, 50}, {-20, 0, -60}, {55, 0, 40}};
  for (size_t k = 0; k < std::size(lows); ++k) {
    const float side = 10.0f + 2.0f * float(k);
    std::vector<Surfel> box = BoxRoom(lows[k], side, 10, glm::vec3(0.0f));
    for (Surfel& b : box) {
      b.normal = -b.normal;
      b.radiosity =
          glm::vec3(0.6f + 0.3f * b.normal.x, 0.5f + 0.4f * b.normal.y, 0.4f + 0.3f * b.normal.z);
    }
    s.insert(s.end(), box.begin(), box.end());
  }
  return s;
}

// Receivers near one corner of Street(): on the ground, and on a low line facing sideways.
inline std::vector<Receiver> StreetCornerReceivers() {
  std::vector<Receiver> rx;
  for (int i = 0; i < 40; ++i) {
    const float a = 0.37f * float(i);
    const glm::vec3 up(0, 1, 0), side = glm::normalize(glm::vec3(std::cos(a), 0.3f, std::sin(a)));
    rx.push_back({glm::vec3(-70.0f + 0.2f * float(i), 0.0f, -72.0f + 0.1f * float(i)), up});
    rx.push_back({glm::vec3(-66.0f, 1.0f + 0.05f * float(i), -70.0f), side});
  }
  return rx;
}

// Receivers on the ground of Street() beside its first box, a few metres from its walls, so that
// the box's nodes of mixed normals lie within the cut's 32 m (BakeLikeStreetOptions).
inline std::vector<Receiver> StreetBoxReceivers() {
  std::vector<Receiver> rx;
  for (int i = 0; i < 40; ++i) {
    rx.push_back({glm::vec3(18.0f + 0.3f * float(i % 8), 0.0f, -20.0f + 0.5f * float(i / 8)),
                  glm::vec3(0, 1, 0)});
  }
  return rx;
}

// The bake's cut (indirect_solve.cc) for Street(): 0.1 sr, mixed-normal nodes from 32 m on, the
// cosine weighting down to 0.25, the ground surfels' pad.
inline GatherOptions BakeLikeStreetOptions() {
  GatherOptions o;
  o.sky_radiance = glm::vec3(1.0f);
  o.max_solid_angle = 0.1f;
  o.far_distance = 32.0f;
  o.min_cosine = 0.25f;
  o.pad_area = 4.0f;
  return o;
}

inline Bounds BoundsOf(const std::vector<Surfel>& surfels, const std::vector<Receiver>& extra) {
  Bounds b{glm::vec3(1e30f), glm::vec3(-1e30f)};
  for (const Surfel& s : surfels) {
    b.lo = glm::min(b.lo, s.position);
    b.hi = glm::max(b.hi, s.position);
  }
  for (const Receiver& r : extra) {
    b.lo = glm::min(b.lo, r.position);
    b.hi = glm::max(b.hi, r.position);
  }
  return b;
}

// `n` receivers at uniform points of [lo, hi]³ with random unit normals.
inline std::vector<Receiver> RandomReceivers(int n, const glm::vec3& lo, const glm::vec3& hi,
                                             uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<Receiver> out(n);
  for (Receiver& r : out) {
    r.position = lo + glm::vec3(u(rng), u(rng), u(rng)) * (hi - lo);
    glm::vec3 d(g(rng), g(rng), g(rng));
    if (glm::length(d) < 1e-3f) d = glm::vec3(0, 0, 1);
    r.normal = glm::normalize(d);
  }
  return out;
}

// Every `stride`-th surfel as a receiver (the gather's real use: surfels gather from surfels).
inline std::vector<Receiver> SurfelReceivers(const std::vector<Surfel>& surfels, int stride) {
  std::vector<Receiver> out;
  for (size_t i = 0; i < surfels.size(); i += size_t(stride)) {
    out.push_back({surfels[i].position, surfels[i].normal});
  }
  return out;
}

}  // namespace cloudgi

#endif  // CLOUDGI_TESTS_OCTREE_GATHER_TEST_UTIL_H_
