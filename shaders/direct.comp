#version 450
#extension GL_GOOGLE_include_directive : require
// Direct light of the unshadowed lights (issue 2; shadowed point/spot lights go through
// direct_shadowed.comp): per covered texel, the sum over a batch of lights of
// E / pi * colour (cd/m^2; design "Units, once"). Batches keep the per-invocation loop far below
// lavapipe's 65,535-iteration cut; the host accumulates batches in a fixed order.
#include "common.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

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

void main() {
  const ivec2 p = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(p, pc.size))) return;
  const vec4 position = imageLoad(g_position, p);
  vec3 sum = pc.accumulate != 0u ? imageLoad(radiance, p).rgb : vec3(0.0);
  if (position.w > 0.0) {
    const vec3 n = imageLoad(g_normal, p).xyz;
    for (uint i = 0u; i < pc.light_count; ++i) {
      vec3 to_light;
      sum += LightRadiance(lights[pc.first_light + i], position.xyz, n, to_light);
    }
  }
  imageStore(radiance, p, vec4(sum, position.w));
}
