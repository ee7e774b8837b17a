// Shared by shaders/octree/*.comp (included through -I server/bake/octree by cloudgi_add_shaders).
// Layouts mirror server/bake/octree/octree_gpu.cc; SH mirror server/bake/octree/sh.cc.
#ifndef CLOUDGI_OCTREE_COMMON_GLSL_
#define CLOUDGI_OCTREE_COMMON_GLSL_

// Workgroup size and items per invocation of the blocked kernels (scan, radix sort): one
// workgroup owns kBlock consecutive elements, each invocation kItems consecutive ones.
#define kWg 256u
#define kItems 8u
#define kBlock (kWg * kItems)
#define kRadixBits 4u
#define kRadixDigits 16u
#define kShCoeffs 9

struct GpuSurfel {
  vec4 pos_area;   // world m, w = area m²
  vec4 normal;     // unit, w unused
  vec4 radiosity;  // lm/m², w unused
};

struct GpuNode {
  vec4 lo_area;   // xyz bounds min, w = area
  vec4 hi;        // xyz bounds max
  vec4 mean_pos;  // area-weighted mean position (running weighted sum while leaves accumulate)
  vec4 mean_nrm;  // area-weighted mean normal, not normalised (likewise)
  uvec4 info;     // key, level, first (child level-local / sorted surfel), count
};

#define kInf uintBitsToFloat(0x7f800000u)

float[kShCoeffs] ShEval2(vec3 d) {
  float y[kShCoeffs];
  y[0] = 0.282094792;
  y[1] = 0.488602512 * d.y;
  y[2] = 0.488602512 * d.z;
  y[3] = 0.488602512 * d.x;
  y[4] = 1.092548431 * d.x * d.y;
  y[5] = 1.092548431 * d.y * d.z;
  y[6] = 0.315391565 * (3.0 * d.z * d.z - 1.0);
  y[7] = 1.092548431 * d.x * d.z;
  y[8] = 0.546274215 * (d.x * d.x - d.y * d.y);
  return y;
}

// Zonal factors (Funk–Hecke) of |cos| and max(cos, 0) for l = 0, 1, 2 (sh.h).
const float kAbsZonal[3] = float[3](6.283185307, 0.0, 1.570796327);
const float kClampedZonal[3] = float[3](3.141592654, 2.094395102, 0.785398163);

int ShBand(int k) { return k == 0 ? 0 : (k < 4 ? 1 : 2); }

shared uint s_scan[kWg];

// Exclusive prefix sum of `v` over the workgroup (Hillis–Steele, 8 steps); `total` gets the sum.
// Every invocation of the workgroup must call it (it has barriers).
uint WorkgroupExclusiveScan(uint v, out uint total) {
  const uint t = gl_LocalInvocationID.x;
  s_scan[t] = v;
  barrier();
  for (uint off = 1u; off < kWg; off <<= 1u) {
    const uint add = t >= off ? s_scan[t - off] : 0u;
    barrier();
    s_scan[t] += add;
    barrier();
  }
  total = s_scan[kWg - 1u];
  const uint inclusive = s_scan[t];
  barrier();
  return inclusive - v;
}

#endif  // CLOUDGI_OCTREE_COMMON_GLSL_

// ---- The gather (gather_round.comp / gather_resolve.comp; mirrors gather_gpu.cc) ----
#define kGatherWg 64u
// Elements staged in shared memory at a time (3 vec4 each: 12 KiB), plus one index list per
// subgroup (8 KiB); culling needs subgroups of >= 8 lanes (lavapipe: 8), else it is off.
#define kGatherChunk 256u
#define kGatherMaxSubgroups 8u

struct GatherFrame {
  vec4 origin;     // xyz offset origin, w = jitter pattern (uint bits)
  vec4 normal;     // xyz
  vec4 tangent;    // xyz
  vec4 bitangent;  // xyz
};
