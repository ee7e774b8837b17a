#version 450
// Adds the interpolated indirect light (E_indirect / pi, cd/m^2, computed on the CPU, one value
// per texel) to the direct radiance of every covered G-buffer sample of the texel, before
// down-sampling and the gutter.
layout(local_size_x = 8, local_size_y = 8) in;
layout(set = 0, binding = 0, rgba32f) uniform image2D radiance;
layout(set = 0, binding = 1, std430) readonly buffer Indirect { vec4 indirect[]; };
layout(push_constant) uniform Push {
  ivec2 size;          // samples
  int supersample;     // samples per texel per axis
  int texels_per_row;  // of `indirect`
}
pc;

void main() {
  const ivec2 p = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(p, pc.size))) return;
  const vec4 r = imageLoad(radiance, p);
  if (r.w <= 0.0) return;
  const ivec2 t = p / pc.supersample;
  imageStore(radiance, p, vec4(r.rgb + indirect[t.y * pc.texels_per_row + t.x].rgb, r.w));
}
