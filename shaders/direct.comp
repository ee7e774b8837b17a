#version 450
#extension GL_GOOGLE_include_directive : require
// Direct light without shadows (issue 2): per covered texel, the sum over a batch of lights of
// E / pi * colour (cd/m^2; design "Units, once"). Batches keep the per-invocation loop far below
// lavapipe's 65,535-iteration cut; the host accumulates batches in a fixed order.
#include "common.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

struct GpuLight {
  vec4 position_type;    // world xyz (metres), w = 0 point, 1 spot, 2 directional
  vec4 direction_range;  // unit direction the light travels, w = range (0 = unbounded)
  vec4 color_intensity;  // linear rgb, w = cd (point/spot) or lux (directional)
  vec4 cone;             // x = cos(outer), y = cos(inner)
};

layout(set = 0, binding = 0, rgba32f) uniform readonly image2D g_position;
layout(set = 0, binding = 1, rgba32f) uniform readonly image2D g_normal;
layout(set = 0, binding = 2, rgba32f) uniform image2D radiance;  // rgb, w = coverage
layout(set = 0, binding = 3, std430) readonly buffer Lights { GpuLight lights[]; };

layout(push_constant) uniform Push {
  ivec2 size;
  uint first_light;
  uint light_count;
  uint accumulate;  // 0: first batch overwrites
}
pc;

// Outgoing radiance of a white Lambertian texel at x with unit normal n from one light.
vec3 LightRadiance(GpuLight light, vec3 x, vec3 n) {
  const int type = int(light.position_type.w);
  const vec3 dir = light.direction_range.xyz;
  vec3 to_light;
  float e;  // irradiance at normal incidence, lux
  if (type == 2) {
    to_light = -dir;
    e = light.color_intensity.w;
  } else {
    const vec3 d = light.position_type.xyz - x;
    const float dist2 = max(dot(d, d), 1e-12);
    const float dist = sqrt(dist2);
    to_light = d / dist;
    e = light.color_intensity.w / dist2;
    const float range = light.direction_range.w;
    if (range > 0.0) {
      const float r = dist / range;
      const float window = clamp(1.0 - r * r * r * r, 0.0, 1.0);
      e *= window * window;
    }
    if (type == 1) {
      const float cd = dot(dir, -to_light);
      const float t = clamp((cd - light.cone.x) / max(1e-3, light.cone.y - light.cone.x), 0.0, 1.0);
      e *= t * t;
    }
  }
  const float cos_theta = max(dot(n, to_light), 0.0);
  return light.color_intensity.rgb * (e * cos_theta / kPi);
}

void main() {
  const ivec2 p = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(p, pc.size))) return;
  const vec4 position = imageLoad(g_position, p);
  vec3 sum = pc.accumulate != 0u ? imageLoad(radiance, p).rgb : vec3(0.0);
  if (position.w > 0.0) {
    const vec3 n = imageLoad(g_normal, p).xyz;
    for (uint i = 0u; i < pc.light_count; ++i) {
      sum += LightRadiance(lights[pc.first_light + i], position.xyz, n);
    }
  }
  imageStore(radiance, p, vec4(sum, position.w));
}
