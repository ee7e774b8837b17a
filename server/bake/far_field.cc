#include "server/bake/far_field.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <utility>

namespace cloudgi {
namespace {

// Distance (m) from p to the box; 0 inside.
float DistanceToBox(const glm::vec3& p, const Bounds& b) {
  return glm::length(glm::max(glm::max(b.lo - p, p - b.hi), glm::vec3(0.0f)));
}

// 0..5: +x, −x, +y, −y, +z, −z, whichever component of n is largest in magnitude.
int64_t NormalBucket(const glm::vec3& n) {
  const glm::vec3 a = glm::abs(n);
  const int axis = a.x >= a.y && a.x >= a.z ? 0 : (a.y >= a.z ? 1 : 2);
  return 2 * axis + (n[axis] < 0 ? 1 : 0);
}

}  // namespace

FarField MergeFarField(const CoarseView& coarse, const std::vector<bool>& near,
                       const Bounds& receivers, float ratio) {
  return MergeFarField(coarse.surfels, coarse.models, coarse.radiosity, nullptr, near, receivers,
                       ratio);
}

FarField MergeFarField(absl::Span<const Surfel> surfels, absl::Span<const int32_t> models,
                       const std::vector<absl::Span<const glm::vec3>>& radiosity,
                       const std::vector<bool>* skip, const std::vector<bool>& near,
                       const Bounds& receivers, float ratio) {
  FarField out;
  const size_t bounces = radiosity.size();
  out.radiosity.resize(bounces);
  const auto is_far = [&](size_t i) {
    return !near[static_cast<size_t>(models[i])] && !(skip && (*skip)[i]);
  };
  double area_sum = 0;
  size_t far = 0;
  for (size_t i = 0; i < surfels.size(); ++i) {
    if (is_far(i)) area_sum += surfels[i].area, ++far;
  }
  if (far == 0) return out;
  // The cloud's spacing (m): the smallest cell side worth merging into.
  const float base = std::max(1e-4f, static_cast<float>(std::sqrt(area_sum / far)));
  using Key = std::array<int64_t, 5>;  // level, cell x, y, z, normal bucket
  std::vector<std::pair<Key, uint32_t>> cells;
  auto keep = [&](size_t i) {
    out.surfels.push_back(surfels[i]);
    for (size_t k = 0; k < bounces; ++k) out.radiosity[k].push_back(radiosity[k][i]);
  };
  for (size_t i = 0; i < surfels.size(); ++i) {
    if (!is_far(i)) continue;
    const Surfel& s = surfels[i];
    const float want = ratio * DistanceToBox(s.position, receivers);
    if (!(want >= 2.0f * base)) {
      keep(i);
      continue;
    }
    const int level = static_cast<int>(std::floor(std::log2(want / base)));
    const double side = std::ldexp(static_cast<double>(base), level);
    const glm::dvec3 c = glm::floor(glm::dvec3(s.position) / side);
    cells.push_back({Key{level, static_cast<int64_t>(c.x), static_cast<int64_t>(c.y),
                         static_cast<int64_t>(c.z), NormalBucket(s.normal)},
                     static_cast<uint32_t>(i)});
  }
  std::sort(cells.begin(), cells.end());
  for (size_t begin = 0; begin < cells.size();) {
    size_t end = begin;
    double area = 0;
    glm::dvec3 position(0.0), normal(0.0), albedo(0.0), emission(0.0);
    std::vector<glm::dvec3> power(bounces, glm::dvec3(0.0));
    for (; end < cells.size() && cells[end].first == cells[begin].first; ++end) {
      const uint32_t i = cells[end].second;
      const Surfel& s = surfels[i];
      const double a = s.area;
      area += a;
      position += a * glm::dvec3(s.position);
      normal += a * glm::dvec3(s.normal);
      albedo += a * glm::dvec3(s.albedo);
      emission += a * glm::dvec3(s.emission);
      for (size_t k = 0; k < bounces; ++k) power[k] += a * glm::dvec3(radiosity[k][i]);
    }
    // One bucket's normals share the sign of their largest component, so |Σ A n| ≥ Σ A / √3.
    const double projected = glm::length(normal);
    if (area > 0 && projected > 0) {
      Surfel m;
      m.position = glm::vec3(position / area);
      m.normal = glm::vec3(normal / projected);
      m.area = static_cast<float>(projected);
      m.albedo = glm::vec3(albedo / area);
      m.emission = glm::vec3(emission / projected);
      out.surfels.push_back(m);
      for (size_t k = 0; k < bounces; ++k) {
        out.radiosity[k].push_back(glm::vec3(power[k] / projected));
      }
    }
    begin = end;
  }
  return out;
}

}  // namespace cloudgi
