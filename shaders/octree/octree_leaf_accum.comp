#version 450
#extension GL_GOOGLE_include_directive : require
// Leaf nodes: sums over their surfels in sorted order, at most pc.chunk surfels per dispatch so
// per-invocation loops stay far below lavapipe's 65,535-iteration cut. Dispatch c (chunk_begin =
// c·chunk) continues the running sums of dispatch c−1; the last one turns sums into means.
// A dispatch covers leaves base .. base + count − 1 (a window of the level, octree_gpu.cc) and
// writes leaf base + i at i of its node buffers.
#include "common.glsl"

layout(local_size_x = 64) in;
layout(std430, set = 0, binding = 0) readonly buffer Surfels { GpuSurfel surfels[]; };
layout(std430, set = 0, binding = 1) readonly buffer Order { uint order[]; };
layout(std430, set = 0, binding = 2) readonly buffer Keys { uint ukeys[]; };
layout(std430, set = 0, binding = 3) readonly buffer First { uint first[]; };
layout(std430, set = 0, binding = 4) buffer Nodes { GpuNode nodes[]; };
layout(std430, set = 0, binding = 5) buffer ShArea { float sh_area[]; };
layout(std430, set = 0, binding = 6) buffer ShPower { float sh_power[]; };  // [node][rgb][k]
layout(push_constant) uniform Push {
  uint count;        // leaves
  uint chunk_begin;  // surfel offset within each leaf handled by this dispatch
  uint chunk;        // surfels per leaf per dispatch
  uint last;         // 1 on the final dispatch
  uint level;
  uint base;  // the window's first leaf
} pc;

void main() {
  const uint o = gl_GlobalInvocationID.x;  // in the window
  if (o >= pc.count) return;
  const uint j = pc.base + o;  // in the level
  const uint begin = first[j] + pc.chunk_begin;
  const uint end = min(first[j + 1u], begin + pc.chunk);
  if (begin >= end && pc.last == 0u) return;
  GpuNode node;
  float a[kShCoeffs];
  float p[3 * kShCoeffs];
  if (pc.chunk_begin == 0u) {
    node.lo_area = vec4(kInf, kInf, kInf, 0.0);
    node.hi = vec4(-kInf, -kInf, -kInf, 0.0);
    node.mean_pos = vec4(0.0);
    node.mean_nrm = vec4(0.0);
    node.info = uvec4(ukeys[j], pc.level, first[j], first[j + 1u] - first[j]);
    for (int k = 0; k < kShCoeffs; ++k) a[k] = 0.0;
    for (int k = 0; k < 3 * kShCoeffs; ++k) p[k] = 0.0;
  } else {
    node = nodes[o];
    for (int k = 0; k < kShCoeffs; ++k) a[k] = sh_area[o * kShCoeffs + k];
    for (int k = 0; k < 3 * kShCoeffs; ++k) p[k] = sh_power[o * 3 * kShCoeffs + k];
  }
  for (uint i = begin; i < end; ++i) {
    const GpuSurfel s = surfels[order[i]];
    const float area = s.pos_area.w;
    node.lo_area.w += area;
    node.lo_area.xyz = min(node.lo_area.xyz, s.pos_area.xyz);
    node.hi.xyz = max(node.hi.xyz, s.pos_area.xyz);
    node.mean_pos.xyz += area * s.pos_area.xyz;
    node.mean_nrm.xyz += area * s.normal.xyz;
    float y[kShCoeffs] = ShEval2(s.normal.xyz);
    for (int k = 0; k < kShCoeffs; ++k) {
      a[k] += area * kAbsZonal[ShBand(k)] * y[k];
      const float w = area * kClampedZonal[ShBand(k)] * y[k];
      for (int c = 0; c < 3; ++c) p[c * kShCoeffs + k] += s.radiosity[c] * w;
    }
  }
  if (pc.last != 0u) {
    const float total = node.lo_area.w;
    if (total > 0.0) {
      node.mean_pos.xyz = node.mean_pos.xyz / total;
      node.mean_nrm.xyz = node.mean_nrm.xyz / total;
    } else {
      node.mean_pos.xyz = 0.5 * (node.lo_area.xyz + node.hi.xyz);
      node.mean_nrm.xyz = vec3(0.0);
    }
  }
  nodes[o] = node;
  for (int k = 0; k < kShCoeffs; ++k) sh_area[o * kShCoeffs + k] = a[k];
  for (int k = 0; k < 3 * kShCoeffs; ++k) sh_power[o * 3 * kShCoeffs + k] = p[k];
}
