#version 450
#extension GL_GOOGLE_include_directive : require
// meta[1] = the largest leaf surfel count, so the host can split leaf aggregation into
// dispatches of bounded loops. atomicMax on integers: the result does not depend on order.
#include "common.glsl"

layout(local_size_x = 256) in;
layout(std430, set = 0, binding = 0) readonly buffer First { uint first[]; };
layout(std430, set = 0, binding = 1) buffer Meta { uint meta[]; };
layout(push_constant) uniform Push { uint count; } pc;

void main() {
  const uint j = gl_GlobalInvocationID.x;
  if (j >= pc.count) return;
  atomicMax(meta[1], first[j + 1u] - first[j]);
}
