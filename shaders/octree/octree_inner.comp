#version 450
#extension GL_GOOGLE_include_directive : require
// Inner nodes of one level: sums of their (at most 8) children in key order. A dispatch covers
// nodes base .. base + count − 1 (a window of the level, octree_gpu.cc): node j is written at
// j − out_base, its child c read at c − child_base.
#include "common.glsl"

layout(local_size_x = 64) in;
layout(std430, set = 0, binding = 0) readonly buffer Keys { uint ukeys[]; };
layout(std430, set = 0, binding = 1) readonly buffer First { uint first[]; };
layout(std430, set = 0, binding = 2) readonly buffer Children { GpuNode children[]; };
layout(std430, set = 0, binding = 3) readonly buffer ChildArea { float child_area[]; };
layout(std430, set = 0, binding = 4) readonly buffer ChildPower { float child_power[]; };
layout(std430, set = 0, binding = 5) writeonly buffer Nodes { GpuNode nodes[]; };
layout(std430, set = 0, binding = 6) writeonly buffer ShArea { float sh_area[]; };
layout(std430, set = 0, binding = 7) writeonly buffer ShPower { float sh_power[]; };
layout(push_constant) uniform Push {
  uint count;
  uint level;
  uint base;
  uint out_base;
  uint child_base;
} pc;

void main() {
  if (gl_GlobalInvocationID.x >= pc.count) return;
  const uint j = pc.base + gl_GlobalInvocationID.x;
  const uint o = j - pc.out_base;
  const uint begin = first[j], end = first[j + 1u];
  vec3 lo = vec3(kInf), hi = vec3(-kInf), wpos = vec3(0.0), wnrm = vec3(0.0);
  float area = 0.0;
  float a[kShCoeffs];
  float p[3 * kShCoeffs];
  for (int k = 0; k < kShCoeffs; ++k) a[k] = 0.0;
  for (int k = 0; k < 3 * kShCoeffs; ++k) p[k] = 0.0;
  for (uint c = begin; c < end; ++c) {
    const uint i = c - pc.child_base;
    const GpuNode child = children[i];
    area += child.lo_area.w;
    lo = min(lo, child.lo_area.xyz);
    hi = max(hi, child.hi.xyz);
    wpos += child.lo_area.w * child.mean_pos.xyz;
    wnrm += child.lo_area.w * child.mean_nrm.xyz;
    for (int k = 0; k < kShCoeffs; ++k) a[k] += child_area[i * kShCoeffs + k];
    for (int k = 0; k < 3 * kShCoeffs; ++k) p[k] += child_power[i * 3 * kShCoeffs + k];
  }
  GpuNode node;
  node.lo_area = vec4(lo, area);
  node.hi = vec4(hi, 0.0);
  node.mean_pos = vec4(area > 0.0 ? wpos / area : 0.5 * (lo + hi), 0.0);
  node.mean_nrm = vec4(area > 0.0 ? wnrm / area : vec3(0.0), 0.0);
  node.info = uvec4(ukeys[j], pc.level, begin, end - begin);
  nodes[o] = node;
  for (int k = 0; k < kShCoeffs; ++k) sh_area[o * kShCoeffs + k] = a[k];
  for (int k = 0; k < 3 * kShCoeffs; ++k) sh_power[o * 3 * kShCoeffs + k] = p[k];
}
