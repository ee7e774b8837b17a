#version 450
#extension GL_GOOGLE_include_directive : require
// Blocked exclusive prefix sum, first pass: each workgroup scans its kBlock elements in place
// and writes their total to sums[workgroup].
#include "common.glsl"

layout(local_size_x = 256) in;
layout(std430, set = 0, binding = 0) buffer Data { uint data[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Sums { uint sums[]; };
layout(push_constant) uniform Push { uint n; } pc;

void main() {
  const uint base = gl_WorkGroupID.x * kBlock + gl_LocalInvocationID.x * kItems;
  uint v[kItems];
  uint run = 0u;
  for (uint k = 0u; k < kItems; ++k) {
    v[k] = base + k < pc.n ? data[base + k] : 0u;
    run += v[k];
  }
  uint total;
  uint prefix = WorkgroupExclusiveScan(run, total);
  for (uint k = 0u; k < kItems; ++k) {
    if (base + k < pc.n) data[base + k] = prefix;
    prefix += v[k];
  }
  if (gl_LocalInvocationID.x == 0u) sums[gl_WorkGroupID.x] = total;
}
