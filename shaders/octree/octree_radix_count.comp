#version 450
#extension GL_GOOGLE_include_directive : require
// LSD radix sort, pass 1: per-block digit histogram, stored digit-major
// (counts[digit * blocks + block]) so one exclusive scan gives every block's scatter base.
// The shared-memory atomics only count: the result does not depend on their order.
#include "common.glsl"

layout(local_size_x = 256) in;
layout(std430, set = 0, binding = 0) readonly buffer Keys { uint keys[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Counts { uint counts[]; };
layout(push_constant) uniform Push { uint n; uint shift; uint blocks; } pc;

shared uint s_hist[kRadixDigits];

void main() {
  const uint t = gl_LocalInvocationID.x;
  if (t < kRadixDigits) s_hist[t] = 0u;
  barrier();
  const uint base = gl_WorkGroupID.x * kBlock + t * kItems;
  for (uint k = 0u; k < kItems; ++k) {
    if (base + k < pc.n) atomicAdd(s_hist[(keys[base + k] >> pc.shift) & (kRadixDigits - 1u)], 1u);
  }
  barrier();
  if (t < kRadixDigits) counts[t * pc.blocks + gl_WorkGroupID.x] = s_hist[t];
}
