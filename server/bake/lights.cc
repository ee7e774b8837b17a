#include "server/bake/lights.h"

#include <cmath>
#include <limits>

namespace cloudgi {

Bounds WorldBounds(const std::vector<glm::vec3>& positions, const glm::mat4& world) {
  Bounds b{glm::vec3(std::numeric_limits<float>::max()),
           glm::vec3(std::numeric_limits<float>::lowest())};
  for (const glm::vec3& p : positions) {
    const glm::vec3 w = glm::vec3(world * glm::vec4(p, 1.0f));
    b.lo = glm::min(b.lo, w);
    b.hi = glm::max(b.hi, w);
  }
  if (positions.empty()) b = {};
  return b;
}

std::vector<GpuLight> LightsFor(const Scene& scene, const Bounds& bounds,
                                std::vector<std::string>* ids) {
  std::vector<GpuLight> out;
  for (const auto& [id, light] : scene.lights) {
    const bool positional = light.type != LightType::kDirectional;
    if (positional && light.range > 0) {
      const glm::vec3 nearest = glm::clamp(light.position, bounds.lo, bounds.hi);
      if (glm::length(nearest - light.position) >= light.range) continue;
    }
    GpuLight g;
    g.position_type = glm::vec4(light.position, static_cast<float>(light.type));
    g.direction_range = glm::vec4(glm::normalize(light.direction), positional ? light.range : 0);
    g.color_intensity = glm::vec4(light.color, light.intensity);
    g.cone = glm::vec4(std::cos(light.outer_cone_angle), std::cos(light.inner_cone_angle), 0, 0);
    out.push_back(g);
    if (ids) ids->push_back(id);
  }
  return out;
}

}  // namespace cloudgi
