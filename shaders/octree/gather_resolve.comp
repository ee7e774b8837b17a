#version 450
#extension GL_GOOGLE_include_directive : require
// E = π · mean cell radiance per receiver, cells summed in index order; a cell that hit
// nothing (depth still +inf) sees the sky. w = the fraction of cells that hit the back of a
// surfel (radiance stored negative, kBackRadiance). Mirrors GatherIrradianceCpu's sum.
#include "common.glsl"

layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Cells { vec4 cells[]; };
layout(std430, binding = 1) readonly buffer Ranges { uvec2 ranges[]; };  // first, count
layout(std430, binding = 2) writeonly buffer Out { vec4 irradiance[]; };

layout(push_constant) uniform Push {
  vec3 sky;
  uint cell_count;
  uint receivers;
} pc;

void main() {
  const uint r = gl_GlobalInvocationID.x;
  if (r >= pc.receivers) return;
  // An empty cut was never rasterised (its cells were not written): all sky.
  const bool empty = ranges[r].y == 0u;
  vec3 sum = vec3(0.0);
  uint back = 0u;
  for (uint c = 0u; c < pc.cell_count; ++c) {
    const vec4 cell = empty ? vec4(0.0, 0.0, 0.0, kInf) : cells[r * pc.cell_count + c];
    sum += cell.w == kInf ? pc.sky : max(cell.xyz, vec3(0.0));
    back += cell.w != kInf && cell.x < 0.0 ? 1u : 0u;
  }
  irradiance[r] = vec4(sum * (3.14159265358979 / float(pc.cell_count)),
                       float(back) / float(pc.cell_count));
}
