// Lights as the direct-light shader reads them, and their per-model culling.
#ifndef CLOUDGI_SERVER_BAKE_LIGHTS_H_
#define CLOUDGI_SERVER_BAKE_LIGHTS_H_

#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "common/scene.h"

namespace cloudgi {

// std430 layout of GpuLight in shaders/common.glsl.
struct GpuLight {
  glm::vec4 position_type;    // world xyz (m), w = 0 point, 1 spot, 2 directional
  glm::vec4 direction_range;  // unit travel direction, w = range (m, 0 = unbounded)
  glm::vec4 color_intensity;  // linear rgb, w = cd or lux
  glm::vec4 cone;             // x = cos(outer), y = cos(inner)
};
static_assert(sizeof(GpuLight) == 64);

struct Bounds {
  glm::vec3 lo{0.0f};
  glm::vec3 hi{0.0f};
};

// World-space bounds of the mesh positions under `world`.
Bounds WorldBounds(const std::vector<glm::vec3>& positions, const glm::mat4& world);

// The lights of `scene` that can reach `bounds` (a light with a range further than it from the
// box is dropped), packed for the GPU in scene order (sorted by id: deterministic). When `ids`
// is given it receives the id of each returned light, in the same order.
std::vector<GpuLight> LightsFor(const Scene& scene, const Bounds& bounds,
                                std::vector<std::string>* ids = nullptr);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_LIGHTS_H_
