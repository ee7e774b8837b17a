#version 450
// Sun shadow mask (issue 3): the visibility (0..1) of one sun for every G-buffer sample of a
// model, from one uploaded region of the sun's orthographic map (metres along the sun direction
// below the map's near plane; 1e30 = no caster). A map is uploaded in chunks: this dispatch
// writes only samples whose projection falls in pc.core; the region adds kSunMaskMargin texels
// around it, more than any tap below reaches (normal lift <= 33.25 texels + disk <= 32). A
// few chunks each take a dispatch over the whole G-buffer, the first of which (pc.mode 2) also
// writes 1 (lit) to the samples outside its core. With more, a first dispatch (mode 1: Bin
// below) writes 1 everywhere and finds each chunk's rectangle of samples, and each chunk's
// dispatch (mode 0) runs over its rectangle alone. One shader for all three: lavapipe keeps a
// pipeline's compiled state for the whole bake (heaptrack: 8.6 MiB for the octree build's and
// the gather's 12 kernels).
// Visibility is PCSS-style like direct_shadowed.comp, but all rays are parallel: lateral
// quantities are map texels, depths metres. A blocker `depth` metres above the receiver hides
// part of a sun of angular radius a within depth * tan(a) of it. Loop: 16 + 32 x 4 (block
// fetches, see Lit) = 144 iterations per sample at most (fewer when super-sampled, see
// InterleavedTaps), far below lavapipe's 65,535.
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

layout(set = 0, binding = 0, rgba32f) uniform readonly image2D g_position;
layout(set = 0, binding = 1, rgba32f) uniform readonly image2D g_normal;
layout(set = 0, binding = 2, r32f) uniform writeonly image2D mask;
// The uploaded region's depths, row-major, pc.region.z texels a row.
layout(set = 0, binding = 3, std430) readonly buffer Region { float region_map[]; };
// Bin: per chunk, row-major, the samples [x0, x1) x [y0, y1) that may be its own; x0 > x1: none.
layout(set = 0, binding = 4, std430) buffer Rects { ivec4 rects[]; };

layout(push_constant) uniform Push {
  vec4 axis_u;   // u (map texels) = dot(xyz, p) + w
  vec4 axis_v;   // v (map texels)
  vec4 axis_z;   // depth (m) = dot(xyz, p) + w; xyz = the sun's travel direction
  vec4 params;   // x = texel size (m), y = tan(angular radius of the sun)
  ivec4 region;  // uploaded region: origin (map texels), size. Bin: the grid's first core corner
                 // (map texels), the core side, the columns
  ivec4 core;    // samples projecting into [x0, x1) x [y0, y1) belong to this dispatch. Bin:
                 // one past the grid's last core texel (map texels), the rows
  ivec2 size;    // G-buffer size
  ivec2 base;    // the first sample of this dispatch's rectangle
  ivec2 origin;  // this G-buffer chunk's first sample in the model's G-buffer
  int supersample;  // G-buffer samples per texel per axis (tap interleaving, common.glsl)
  int mode;         // 0: a chunk; 1: Bin (base 0); 2: the first of a few chunks (base 0)
}
pc;

// The blocker search is shared by at most two samples: each sample's penumbra estimate needs
// most of the taps (a sample whose few taps all missed the blocker would fall back to a hard
// edge: with 4 of 64 taps per sample the penumbra test's error grew from 0.13 to 0.18).
const uint kSearchTaps = 16u;
const uint kSearchStride = 2u;
const uint kFilterTaps = 32u;
const float kGoldenAngle = 2.39996323;
const float kMinFilterTexels = 0.75;  // PCF radius floor: anti-aliases hard shadow edges
const float kMaxFilterTexels = 32.0;  // cap on the penumbra and blocker-search radii
const float kOffsetMargin = 1.25;     // texels of normal offset beyond the slope's share
const float kDistanceBias = 0.1;      // texels (as depth)
const float kNothing = 1e30;

float Stored(vec2 uv) {
  const ivec2 t = ivec2(floor(uv)) - pc.region.xy;
  if (any(lessThan(t, ivec2(0))) || any(greaterThanEqual(t, pc.region.zw))) return kNothing;
  return abs(region_map[t.y * pc.region.z + t.x]);  // BLEND casters are stored negative
}

// Whether map position uv is lit against `reference` (m): 0 or 1 from its own texel, except
// where the even-aligned 2x2 block holding it (one period of the BLEND casters' pattern) has a
// BLEND texel (stored negative): then the lit fraction of the block, as in
// direct_shadowed.comp. Blocks are aligned in whole-map texels (region origins may be odd).
float Lit(vec2 uv, float reference) {
  const ivec2 texel = ivec2(floor(uv));
  const ivec2 base = (texel & ivec2(~1)) - pc.region.xy;
  vec4 s;  // the block, row-major; kNothing outside the region
  for (int k = 0; k < 4; ++k) {
    const ivec2 t = base + ivec2(k & 1, k >> 1);
    s[k] = any(lessThan(t, ivec2(0))) || any(greaterThanEqual(t, pc.region.zw))
               ? kNothing
               : region_map[t.y * pc.region.z + t.x];
  }
  if (any(lessThan(s, vec4(0.0)))) {
    return dot(vec4(greaterThanEqual(abs(s), vec4(reference))), vec4(0.25));
  }
  const ivec2 q = texel & ivec2(1);
  return s[q.x + 2 * q.y] >= reference ? 1.0 : 0.0;
}

vec2 MapUv(vec3 p) {
  return vec2(dot(pc.axis_u.xyz, p) + pc.axis_u.w, dot(pc.axis_v.xyz, p) + pc.axis_v.w);
}
float Depth(vec3 p) { return dot(pc.axis_z.xyz, p) + pc.axis_z.w; }

Taps g_search, g_filter;  // this sample's share of the two disks

// Tap k of `count` on a fixed Vogel disk of radius `radius` (texels).
vec2 Disk(uint k, uint count, float radius) {
  const float r = radius * sqrt((float(k) + 0.5) / float(count));
  const float phi = float(k) * kGoldenAngle;
  return r * vec2(cos(phi), sin(phi));
}

float Visibility(vec3 x, vec3 n) {
  const float texel = pc.params.x;
  const float tan_source = pc.params.y;
  const vec3 d = pc.axis_z.xyz;
  const vec3 right = pc.axis_u.xyz * texel, up = pc.axis_v.xyz * texel;  // unit
  float radius = kMinFilterTexels;  // texels
  if (tan_source > 0.0) {
    // A tap r texels away is a blocker when it is high enough above the receiver for its
    // penumbra to reach here (depth * tan >= r): far-off or low geometry does not count.
    const vec3 x_search = x + n * ((kMinFilterTexels + kOffsetMargin) * texel);
    const vec2 uv = MapUv(x_search);
    const float reference = Depth(x_search) - kDistanceBias * texel;
    float sum = 0.0, found = 0.0;
    for (uint k = 0u; k < g_search.count; ++k) {
      const vec2 o = Disk(TapIndex(g_search, k), g_search.total, kMaxFilterTexels);
      const float stored = Stored(uv + o);
      if (stored < reference - max(length(o) * texel / tan_source, length(o) * texel)) {
        sum += stored;
        found += 1.0;
      }
    }
    if (found > 0.0) {
      const float above = max(reference - sum / found, 0.0);  // metres
      radius = clamp(above * tan_source / texel, kMinFilterTexels, kMaxFilterTexels);
    }
  }
  // Bias as in direct_shadowed.comp: lift along n by the slope's share of the disk plus a
  // margin; each tap's reference follows the receiver plane where it rises towards the sun,
  // by at most the tap's lateral offset.
  const float cos_incidence = clamp(dot(n, -d), 0.0, 1.0);
  const float sin_incidence = sqrt(1.0 - cos_incidence * cos_incidence);
  const float offset = radius * max(sin_incidence - cos_incidence, 0.0) + kOffsetMargin;
  const vec3 lookup = x + n * (offset * texel);
  const vec2 uv = MapUv(lookup);
  const float centre = Depth(lookup);
  const float dn = dot(n, d);  // < 0: the receiver faces the sun
  float lit = 0.0;
  for (uint k = 0u; k < g_filter.count; ++k) {
    const vec2 o = Disk(TapIndex(g_filter, k), g_filter.total, radius);
    const float lateral = length(o) * texel;
    const vec3 o_world = (o.x * right + o.y * up) * texel;
    const float rise = dn < -1e-4 ? clamp(-dot(n, o_world) / dn, -lateral, 0.0) : 0.0;
    lit += Lit(uv + o, centre + rise - kDistanceBias * texel);
  }
  return lit / float(g_filter.count);
}

// Writes 1 (lit) to sample p and adds it to the rectangle of every chunk within one texel of its
// projection: a chunk's own dispatch decides ownership with its own arithmetic, which may round
// a sample on a core's edge the other way. Integer atomics: the rectangles do not depend on the
// order of invocations.
void Bin(ivec2 p) {
  imageStore(mask, p, vec4(1.0));
  const vec4 position = imageLoad(g_position, p);
  if (!(position.w > 0.0)) return;
  const ivec2 t = ivec2(floor(MapUv(position.xyz)));
  const ivec2 lo = max(t - 1, pc.region.xy), hi = min(t + 1, pc.core.xy - 1);
  if (any(greaterThan(lo, hi))) return;  // beyond every core: stays lit
  const ivec2 c0 = (lo - pc.region.xy) / pc.region.z, c1 = (hi - pc.region.xy) / pc.region.z;
  for (int cy = c0.y; cy <= c1.y; ++cy) {  // at most 2 x 2: a core is >= 64 texels wide
    for (int cx = c0.x; cx <= c1.x; ++cx) {
      const int k = cy * pc.region.w + cx;
      atomicMin(rects[k].x, p.x);
      atomicMin(rects[k].y, p.y);
      atomicMax(rects[k].z, p.x + 1);
      atomicMax(rects[k].w, p.y + 1);
    }
  }
}

void main() {
  const ivec2 p = ivec2(gl_GlobalInvocationID.xy) + pc.base;
  if (any(greaterThanEqual(p, pc.size))) return;
  if (pc.mode == 1) {
    Bin(p);
    return;
  }
  const vec4 position = imageLoad(g_position, p);
  const ivec2 t = ivec2(floor(MapUv(position.xyz)));
  const bool mine = all(greaterThanEqual(t, pc.core.xy)) && all(lessThan(t, pc.core.zw));
  if (position.w > 0.0 && mine) {
    g_search = InterleavedTaps(kSearchTaps, pc.origin + p, pc.supersample, kSearchStride);
    g_filter = InterleavedTaps(kFilterTaps, pc.origin + p, pc.supersample, 64u);
    imageStore(mask, p, vec4(Visibility(position.xyz, imageLoad(g_normal, p).xyz)));
  } else if (pc.mode == 2) {
    imageStore(mask, p, vec4(1.0));  // uncovered, or beyond the map: lit
  }
}
