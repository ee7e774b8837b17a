#version 450
#extension GL_GOOGLE_include_directive : require
// Leaf Morton keys (30 bits, x in bit 0) and the identity permutation to sort along.
#include "common.glsl"

layout(local_size_x = 256) in;
layout(std430, set = 0, binding = 0) readonly buffer Surfels { GpuSurfel surfels[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Keys { uint keys[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Vals { uint vals[]; };
layout(push_constant) uniform Push {
  vec3 lo;      // bounds min, world m
  float scale;  // leaf cells per metre (1024 / largest side)
  uint n;
} pc;

uint Spread(uint v) {
  v &= 0x3ffu;
  v = (v | (v << 16u)) & 0x030000ffu;
  v = (v | (v << 8u)) & 0x0300f00fu;
  v = (v | (v << 4u)) & 0x030c30c3u;
  v = (v | (v << 2u)) & 0x09249249u;
  return v;
}

void main() {
  const uint i = gl_GlobalInvocationID.x;
  if (i >= pc.n) return;
  const vec3 p = surfels[i].pos_area.xyz;
  uvec3 cell;
  for (int a = 0; a < 3; ++a) {
    const float t = floor((p[a] - pc.lo[a]) * pc.scale);
    cell[a] = uint(clamp(t, 0.0, 1023.0));
  }
  keys[i] = Spread(cell.x) | (Spread(cell.y) << 1u) | (Spread(cell.z) << 2u);
  vals[i] = i;
}
