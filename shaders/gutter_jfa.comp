#version 450
#extension GL_GOOGLE_include_directive : require
// One jump-flooding step: adopt the nearest seed seen at offsets {-step, 0, step}^2. Integer
// distances and the packed-coordinate tie-break make it deterministic.
#include "common.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(set = 0, binding = 0, r32ui) uniform readonly uimage2D src;
layout(set = 0, binding = 1, r32ui) uniform writeonly uimage2D dst;
layout(push_constant) uniform Push {
  ivec2 size;
  int step_size;
}
pc;

void main() {
  const ivec2 p = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(p, pc.size))) return;
  uint best = kNoSeed;
  int best_d = 0x7FFFFFFF;
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      const ivec2 q = p + pc.step_size * ivec2(dx, dy);
      if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, pc.size))) continue;
      const uint s = imageLoad(src, q).x;
      if (s == kNoSeed) continue;
      const ivec2 v = UnpackTexel(s) - p;
      const int d = v.x * v.x + v.y * v.y;
      if (d < best_d || (d == best_d && s < best)) {
        best = s;
        best_d = d;
      }
    }
  }
  imageStore(dst, p, uvec4(best));
}
