#version 450
#extension GL_GOOGLE_include_directive : require
// One raster round of the gather, one receiver per workgroup (docs/indirect.md, "Gather"): the
// receiver's cut (disks relative to its origin, in the CPU reference's order, built by
// gather::CollectCut) is tested against every micro-buffer cell's ray, keeping the nearest
// (depth, radiance) per cell in `cells`. One round takes the elements
// [pc.first, pc.first + pc.budget) of each receiver's cut, in chunks of kGatherChunk staged in
// shared memory, so every invocation's loops stay far below lavapipe's 65,535-iteration cut.
// Mirrors gather::TestDisk (gather_setup.cc) exactly: same order, same tie rule (<).
//
// Culling (exact: it only skips tests that cannot hit): cells are stored in Morton order of
// (i, j) (gather::MakeSetup), each invocation owns a contiguous run, so a subgroup's cells form
// a compact patch of the hemisphere with a bounding cone; per chunk a subgroup keeps, in order,
// only the disks whose bounding ball the cone can reach (ballot compaction), and its lanes test
// their cells against those. An aggregate subtends < max_solid_angle, so most tests go away.
#extension GL_KHR_shader_subgroup_ballot : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#include "common.glsl"

layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Elements { vec4 elements[]; };  // 3 vec4 each
layout(std430, binding = 1) readonly buffer Ranges { uvec2 ranges[]; };     // first, count
layout(std430, binding = 2) readonly buffer Frames { GatherFrame frames[]; };
layout(std430, binding = 3) readonly buffer Dirs { vec4 dirs[]; };
layout(std430, binding = 4) buffer Cells { vec4 cells[]; };  // rgb radiance, depth

layout(push_constant) uniform Push {
  uint cell_count;
  uint first;   // this round's first element of every receiver's cut
  uint budget;  // elements per receiver this round (a multiple of kGatherChunk)
} pc;

shared vec4 s_rel_r2[kGatherChunk];
shared vec4 s_nrm[kGatherChunk];  // xyz normal, w = dot(rel, normal)
shared vec4 s_rad[kGatherChunk];
shared uint s_list[kGatherMaxSubgroups * kGatherChunk];  // per subgroup: the disks it may hit

GatherFrame g_frame;
uint g_pattern;

vec3 Ray(uint c) {
  const vec3 d = dirs[g_pattern * pc.cell_count + c].xyz;
  return g_frame.tangent.xyz * d.x + g_frame.bitangent.xyz * d.y + g_frame.normal.xyz * d.z;
}

// Whether a ray within the cone (unit axis, half-angle cos cb / sin sb, cb > 0) can hit the
// disk: the disk lies in the ball (rel, sqrt(r2)) of half-angle asin(R / d) < π/2 seen from the
// origin, so it can only if angle(axis, rel) <= that + the cone's half-angle (< π). Padded by
// 1e-3 both ways so rounding never culls a hit.
bool MayHit(vec4 rel_r2, vec3 axis, float cb, float sb) {
  const float d2 = dot(rel_r2.xyz, rel_r2.xyz);
  const float big_r2 = rel_r2.w * 1.002 + 1e-12;
  if (d2 <= big_r2) return true;
  const float sa = sqrt(big_r2 / d2);
  const float ca = sqrt(max(0.0, 1.0 - sa * sa));
  return dot(rel_r2.xyz, axis) >= (ca * cb - sa * sb - 1e-3) * sqrt(d2);
}

// gather::TestDisk without branches: a ray parallel to the disk gives an infinite or NaN depth,
// which fails the comparisons as TestDisk's early return does.
void TestDisk(vec3 w, vec4 nrm_plane, vec4 rel_r2, vec3 rad, inout vec4 cell) {
  const float depth = nrm_plane.w / dot(w, nrm_plane.xyz);
  const vec3 q = w * depth - rel_r2.xyz;
  if (depth > 0.0 && depth < cell.w && dot(q, q) <= rel_r2.w) cell = vec4(rad, depth);
}

void main() {
  const uint r = gl_WorkGroupID.x;
  const uint t = gl_LocalInvocationID.x;
  const uvec2 range = ranges[r];
  if (range.y <= pc.first) return;  // uniform per workgroup: no barrier is skipped unevenly
  const uint end = min(range.y, pc.first + pc.budget);
  g_frame = frames[r];
  g_pattern = floatBitsToUint(g_frame.origin.w);
  const uint owned = pc.cell_count / kGatherWg;
  const uint c0 = t * owned;  // this invocation's cells: c0 .. c0 + owned - 1
  // The subgroup's bounding cone of rays (axis = normalised mean ray).
  vec3 sum = vec3(0.0);
  for (uint i = 0u; i < owned; ++i) sum += Ray(c0 + i);
  const vec3 axis = normalize(subgroupAdd(sum));
  float cos_min = 1.0;
  for (uint i = 0u; i < owned; ++i) cos_min = min(cos_min, dot(Ray(c0 + i), axis));
  const float cb = subgroupMin(cos_min) - 1e-3;
  const float sb = sqrt(max(0.0, 1.0 - cb * cb));
  const bool cull = cb > 0.0 && gl_NumSubgroups <= kGatherMaxSubgroups;
  const uint list = gl_SubgroupID * kGatherChunk;
  for (uint base = pc.first; base < end; base += kGatherChunk) {
    const uint count = min(kGatherChunk, end - base);
    barrier();  // the previous chunk is fully rasterised
    for (uint e = t; e < count; e += kGatherWg) {
      const uint src = 3u * (range.x + base + e);
      s_rel_r2[e] = elements[src];
      s_nrm[e] = elements[src + 1u];
      s_rad[e] = elements[src + 2u];
    }
    barrier();
    uint n = count;
    if (cull) {  // compact the disks this subgroup may hit, keeping their order
      n = 0u;
      for (uint e0 = 0u; e0 < count; e0 += gl_SubgroupSize) {
        const uint e = e0 + gl_SubgroupInvocationID;
        const bool hit = e < count && MayHit(s_rel_r2[e], axis, cb, sb);
        const uvec4 ballot = subgroupBallot(hit);
        if (hit) s_list[list + n + subgroupBallotExclusiveBitCount(ballot)] = e;
        n += subgroupBallotBitCount(ballot);
      }
      subgroupMemoryBarrierShared();
      subgroupBarrier();
    }
    // Four cells at a time, held in registers, so each disk is read from shared memory once
    // per four tests; a fifth..eighth cell past `owned` is tested but never stored.
    for (uint g = 0u; g < owned; g += 4u) {
      const uint c = c0 + g;
      const uint last = r * pc.cell_count + c0 + owned - 1u;  // stay inside this invocation's run
      const vec3 w0 = Ray(min(c, c0 + owned - 1u));
      const vec3 w1 = Ray(min(c + 1u, c0 + owned - 1u));
      const vec3 w2 = Ray(min(c + 2u, c0 + owned - 1u));
      const vec3 w3 = Ray(min(c + 3u, c0 + owned - 1u));
      const uint at = r * pc.cell_count + c;
      const bool fresh = base == 0u;  // the very first chunk starts from empty cells (depth +inf)
      const vec4 empty = vec4(0.0, 0.0, 0.0, kInf);
      vec4 cell0 = fresh ? empty : cells[min(at, last)];
      vec4 cell1 = fresh ? empty : cells[min(at + 1u, last)];
      vec4 cell2 = fresh ? empty : cells[min(at + 2u, last)];
      vec4 cell3 = fresh ? empty : cells[min(at + 3u, last)];
      for (uint k = 0u; k < n; ++k) {
        // Subgroup-uniform, and known to be: lavapipe then loads the disk once, not per lane.
        const uint e = cull ? subgroupBroadcastFirst(s_list[list + k]) : k;
        const vec4 nrm_plane = s_nrm[e];
        const vec4 rel_r2 = s_rel_r2[e];
        const vec3 rad = s_rad[e].xyz;
        TestDisk(w0, nrm_plane, rel_r2, rad, cell0);
        TestDisk(w1, nrm_plane, rel_r2, rad, cell1);
        TestDisk(w2, nrm_plane, rel_r2, rad, cell2);
        TestDisk(w3, nrm_plane, rel_r2, rad, cell3);
      }
      cells[at] = cell0;
      if (g + 1u < owned) cells[at + 1u] = cell1;
      if (g + 2u < owned) cells[at + 2u] = cell2;
      if (g + 3u < owned) cells[at + 3u] = cell3;
    }
  }
}
