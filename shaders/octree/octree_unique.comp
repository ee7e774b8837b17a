#version 450
#extension GL_GOOGLE_include_directive : require
// Unique, step 1: flags[i] = 1 where the shifted key differs from its predecessor's (keys are
// sorted, so this marks the first element of each run).
#include "common.glsl"

layout(local_size_x = 256) in;
layout(std430, set = 0, binding = 0) readonly buffer Keys { uint keys[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Flags { uint flags[]; };
layout(push_constant) uniform Push { uint n; uint shift; } pc;

void main() {
  const uint i = gl_GlobalInvocationID.x;
  if (i >= pc.n) return;
  flags[i] = (i == 0u || (keys[i] >> pc.shift) != (keys[i - 1u] >> pc.shift)) ? 1u : 0u;
}
