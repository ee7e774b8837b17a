#version 450
#extension GL_GOOGLE_include_directive : require
// Direct light of ONE light whose visibility per sample is a precomputed mask (a sun: see
// sun_mask.comp), added to the radiance image.
#include "common.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

layout(set = 0, binding = 0, rgba32f) uniform readonly image2D g_position;
layout(set = 0, binding = 1, rgba32f) uniform readonly image2D g_normal;
layout(set = 0, binding = 2, rgba32f) uniform image2D radiance;  // rgb, w = coverage
layout(set = 0, binding = 3, std430) readonly buffer Lights { GpuLight lights[]; };
layout(set = 0, binding = 4, r32f) uniform readonly image2D visibility;

layout(push_constant) uniform Push {  // the layout of direct_shadowed.comp's
  ivec2 size;
  ivec2 origin;  // unused
  uint light;    // index into lights
  uint view;     // unused
  uint accumulate;  // 0: overwrite
  int supersample;  // unused
}
pc;

void main() {
  const ivec2 p = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(p, pc.size))) return;
  const vec4 position = imageLoad(g_position, p);
  vec3 sum = pc.accumulate != 0u ? imageLoad(radiance, p).rgb : vec3(0.0);
  if (position.w > 0.0) {
    vec3 to_light;
    const vec3 unshadowed =
        LightRadiance(lights[pc.light], position.xyz, imageLoad(g_normal, p).xyz, to_light);
    sum += unshadowed * imageLoad(visibility, p).r;
  }
  imageStore(radiance, p, vec4(sum, position.w));
}
