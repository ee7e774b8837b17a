#version 450
#extension GL_GOOGLE_include_directive : require
// One round of the gather for one receiver per workgroup (docs/indirect.md, "Gather"):
// invocation 0 resumes the octree traversal from the receiver's saved stack and emits up to
// kGatherChunk disks into shared memory; then every invocation tests its micro-buffer cells'
// rays against them, keeping the nearest (depth, radiance) per cell in `cells`. Mirrors
// server/bake/octree/gather_setup.cc line by line.
#include "common.glsl"

layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Nodes { GpuNode nodes[]; };
layout(std430, binding = 1) readonly buffer ShArea { float sh_area[]; };
layout(std430, binding = 2) readonly buffer ShPower { float sh_power[]; };
layout(std430, binding = 3) readonly buffer Surfels { GpuSurfel surfels[]; };
layout(std430, binding = 4) readonly buffer Frames { GatherFrame frames[]; };
layout(std430, binding = 5) readonly buffer Dirs { vec4 dirs[]; };
layout(std430, binding = 6) buffer State { uint state[]; };
layout(std430, binding = 7) buffer Cells { vec4 cells[]; };  // rgb radiance, depth

layout(push_constant) uniform Push {
  float pad;
  float max_solid_angle;
  float disk_factor;
  uint cell_count;
} pc;

const float kPi = 3.14159265358979;
const float kCoherentNormal = 0.9;
const float kIncoherentShrink = 0.125;

shared vec4 s_rel_r2[kGatherChunk];
shared vec4 s_nrm[kGatherChunk];
shared vec4 s_rad[kGatherChunk];
shared uint s_count;

vec3 g_origin, g_normal;
uint g_count;

void Emit(vec3 rel, float r2, vec3 nrm, vec3 rad) {
  s_rel_r2[g_count] = vec4(rel, r2);
  s_nrm[g_count] = vec4(nrm, 0.0);
  s_rad[g_count] = vec4(rad, 0.0);
  ++g_count;
}

bool Coherent(GpuNode node) {
  return dot(node.mean_nrm.xyz, node.mean_nrm.xyz) >= kCoherentNormal * kCoherentNormal;
}

// 0 cull, 1 descend, 2 aggregate.
uint Classify(GpuNode node) {
  const vec3 c = 0.5 * (node.lo_area.xyz + node.hi.xyz) - g_origin;
  const vec3 h = 0.5 * (node.hi.xyz - node.lo_area.xyz);
  const float m2 = dot(node.mean_nrm.xyz, node.mean_nrm.xyz);
  float rise = pc.pad;
  if (Coherent(node)) {
    const float c_mn = dot(node.mean_nrm.xyz, g_normal) / sqrt(m2);
    rise *= min(1.0, sqrt(max(0.0, 1.0 - c_mn * c_mn)) + sqrt(max(0.0, 1.0 - m2)));
  }
  if (dot(c, g_normal) + dot(h, abs(g_normal)) + rise <= 0.0) return 0u;
  const float radius = length(h) + pc.pad;
  const float r2 = radius * radius;
  const float d2 = dot(c, c);
  if (d2 <= r2) return 1u;
  const float limit = Coherent(node) ? pc.max_solid_angle : pc.max_solid_angle * kIncoherentShrink;
  return kPi * r2 < limit * d2 ? 2u : 1u;
}

void EmitAggregate(uint index, GpuNode node) {
  const vec3 rel = node.mean_pos.xyz - g_origin;
  const vec3 d = normalize(-rel);
  const float y[kShCoeffs] = ShEval2(d);
  float area = 0.0;
  vec3 power = vec3(0.0);
  for (uint k = 0u; k < uint(kShCoeffs); ++k) {
    area += sh_area[index * 9u + k] * y[k];
    power.x += sh_power[index * 27u + k] * y[k];
    power.y += sh_power[index * 27u + 9u + k] * y[k];
    power.z += sh_power[index * 27u + 18u + k] * y[k];
  }
  if (!(area > 0.0)) return;
  const float front = 0.5 * area + 0.5 * node.lo_area.w * dot(node.mean_nrm.xyz, d);
  vec3 nrm = d;
  float r2 = pc.disk_factor * pc.disk_factor * area / kPi;
  if (Coherent(node)) {
    nrm = normalize(node.mean_nrm.xyz);
    r2 = pc.disk_factor * pc.disk_factor * node.lo_area.w / kPi;
  }
  const vec3 rad = front > 1e-6 * node.lo_area.w ? max(power, vec3(0.0)) / (kPi * front) : vec3(0.0);
  Emit(rel, r2, nrm, rad);
}

void EmitSurfel(GpuSurfel s) {
  const vec3 rel = s.pos_area.xyz - g_origin;
  const float r2 = pc.disk_factor * pc.disk_factor * s.pos_area.w / kPi;
  const float c_n = dot(s.normal.xyz, g_normal);
  if (dot(rel, g_normal) + sqrt(r2 * max(0.0, 1.0 - c_n * c_n)) <= 0.0) return;
  const vec3 rad = dot(rel, s.normal.xyz) < 0.0 ? s.radiosity.xyz / kPi : vec3(0.0);
  Emit(rel, r2, s.normal.xyz, rad);
}

void Traverse(uint base) {
  uint sp = state[base];
  uint visits = 0u;
  g_count = 0u;
  while (sp > 0u && g_count < kGatherChunk && visits < kGatherVisits) {
    ++visits;
    --sp;
    const uint index = state[base + 1u + 2u * sp];
    uint offset = state[base + 2u + 2u * sp];
    const GpuNode node = nodes[index];
    if (offset == kGatherFresh) {
      const uint action = Classify(node);
      if (action == 0u) continue;
      if (action == 2u) {
        EmitAggregate(index, node);
        continue;
      }
      if (node.info.y != 10u) {  // inner: children pushed last first, so they pop in order
        for (uint c = node.info.w; c > 0u; --c) {
          state[base + 1u + 2u * sp] = node.info.z + c - 1u;
          state[base + 2u + 2u * sp] = kGatherFresh;
          ++sp;
        }
        continue;
      }
      offset = 0u;
    }
    while (offset < node.info.w && g_count < kGatherChunk && visits < kGatherVisits) {
      ++visits;
      EmitSurfel(surfels[node.info.z + offset]);
      ++offset;
    }
    if (offset < node.info.w) {  // resume this leaf next round
      state[base + 1u + 2u * sp] = index;
      state[base + 2u + 2u * sp] = offset;
      ++sp;
    }
  }
  state[base] = sp;
}

void main() {
  const uint r = gl_WorkGroupID.x;
  const uint t = gl_LocalInvocationID.x;
  const GatherFrame f = frames[r];
  g_origin = f.origin.xyz;
  g_normal = f.normal.xyz;
  if (t == 0u) {
    Traverse(r * kGatherStateWords);
    s_count = g_count;
  }
  barrier();
  const uint count = s_count;
  if (count == 0u) return;
  const uint pattern = floatBitsToUint(f.origin.w);
  for (uint c = t; c < pc.cell_count; c += kGatherWg) {
    const vec3 d = dirs[pattern * pc.cell_count + c].xyz;
    const vec3 w = f.tangent.xyz * d.x + f.bitangent.xyz * d.y + f.normal.xyz * d.z;
    vec4 cell = cells[r * pc.cell_count + c];
    for (uint e = 0u; e < count; ++e) {
      const vec3 nrm = s_nrm[e].xyz;
      const float denom = dot(w, nrm);
      if (denom == 0.0) continue;
      const vec3 rel = s_rel_r2[e].xyz;
      const float depth = dot(rel, nrm) / denom;
      if (!(depth > 0.0 && depth < cell.w)) continue;
      const vec3 q = w * depth - rel;
      if (dot(q, q) > s_rel_r2[e].w) continue;
      cell = vec4(s_rad[e].xyz, depth);
    }
    cells[r * pc.cell_count + c] = cell;
  }
}
