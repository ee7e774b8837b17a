#version 450
#extension GL_GOOGLE_include_directive : require
// Blocked exclusive prefix sum, last pass: adds the scanned block totals to each block.
#include "common.glsl"

layout(local_size_x = 256) in;
layout(std430, set = 0, binding = 0) buffer Data { uint data[]; };
layout(std430, set = 0, binding = 1) readonly buffer Sums { uint sums[]; };
layout(push_constant) uniform Push { uint n; } pc;

void main() {
  const uint base = gl_WorkGroupID.x * kBlock + gl_LocalInvocationID.x * kItems;
  const uint add = sums[gl_WorkGroupID.x];
  for (uint k = 0u; k < kItems; ++k) {
    if (base + k < pc.n) data[base + k] += add;
  }
}
