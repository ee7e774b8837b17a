#version 450
#extension GL_GOOGLE_include_directive : require
// Jump-flooding seeds: covered texels point at themselves, the rest at nothing.
#include "common.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(set = 0, binding = 0, rgba32f) uniform readonly image2D radiance;  // w = coverage
layout(set = 0, binding = 1, r32ui) uniform writeonly uimage2D seeds;
layout(push_constant) uniform Push { ivec2 size; } pc;

void main() {
  const ivec2 p = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(p, pc.size))) return;
  const bool covered = imageLoad(radiance, p).w > 0.0;
  imageStore(seeds, p, uvec4(covered ? PackTexel(p) : kNoSeed));
}
