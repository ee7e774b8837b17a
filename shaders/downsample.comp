#version 450
#extension GL_GOOGLE_include_directive : require
// Super-sample -> texel: the mean radiance of the covered samples of each factor x factor block;
// w = the covered fraction (0 = uncovered, filled later by the gutter). One dispatch per G-buffer
// chunk, written at the chunk's place in the model's texel image.
#include "common.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(set = 0, binding = 0, rgba32f) uniform readonly image2D samples;
layout(set = 0, binding = 1, rgba32f) uniform writeonly image2D texels;
layout(push_constant) uniform Push {
  ivec2 size;    // texels of this chunk (samples' size / factor)
  ivec2 origin;  // where the chunk's first texel goes in `texels`
  int factor;
}
pc;

void main() {
  const ivec2 p = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(p, pc.size))) return;
  vec3 sum = vec3(0.0);
  int covered = 0;
  for (int j = 0; j < pc.factor; ++j) {
    for (int i = 0; i < pc.factor; ++i) {
      const vec4 s = imageLoad(samples, p * pc.factor + ivec2(i, j));
      if (s.w > 0.0) {
        sum += s.rgb;
        ++covered;
      }
    }
  }
  const float n = float(pc.factor * pc.factor);
  imageStore(texels, pc.origin + p, covered > 0 ? vec4(sum / float(covered), float(covered) / n) : vec4(0.0));
}
