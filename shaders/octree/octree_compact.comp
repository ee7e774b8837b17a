#version 450
#extension GL_GOOGLE_include_directive : require
// Unique, step 2 (after the flags were scanned into positions): writes each run's shifted key
// and first index, the sentinel first[count] = n and meta[0] = count.
#include "common.glsl"

layout(local_size_x = 256) in;
layout(std430, set = 0, binding = 0) readonly buffer Keys { uint keys[]; };
layout(std430, set = 0, binding = 1) readonly buffer Pos { uint pos[]; };
layout(std430, set = 0, binding = 2) writeonly buffer UniqueKeys { uint ukeys[]; };
layout(std430, set = 0, binding = 3) writeonly buffer First { uint first[]; };
layout(std430, set = 0, binding = 4) buffer Meta { uint meta[]; };
layout(push_constant) uniform Push { uint n; uint shift; } pc;

void main() {
  const uint i = gl_GlobalInvocationID.x;
  if (i >= pc.n) return;
  const uint key = keys[i] >> pc.shift;
  const bool head = i == 0u || key != (keys[i - 1u] >> pc.shift);
  if (head) {
    ukeys[pos[i]] = key;
    first[pos[i]] = i;
  }
  if (i == pc.n - 1u) {
    const uint count = pos[i] + (head ? 1u : 0u);
    first[count] = pc.n;
    meta[0] = count;
  }
}
