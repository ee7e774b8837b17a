#version 450
#extension GL_GOOGLE_include_directive : require
// Uncovered texels take the radiance of their nearest covered texel (w stays 0 for them).
#include "common.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(set = 0, binding = 0, rgba32f) uniform readonly image2D radiance;
layout(set = 0, binding = 1, r32ui) uniform readonly uimage2D seeds;
layout(set = 0, binding = 2, rgba32f) uniform writeonly image2D result;
layout(push_constant) uniform Push { ivec2 size; } pc;

void main() {
  const ivec2 p = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(p, pc.size))) return;
  const vec4 own = imageLoad(radiance, p);
  vec4 value = own;
  if (own.w <= 0.0) {
    const uint s = imageLoad(seeds, p).x;
    value = s == kNoSeed ? vec4(0.0) : vec4(imageLoad(radiance, UnpackTexel(s)).rgb, 0.0);
  }
  imageStore(result, p, value);
}
