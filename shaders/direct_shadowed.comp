#version 450
#extension GL_GOOGLE_include_directive : require
// Direct light of ONE shadowed point or spot light (issue 3), added to the radiance image.
// Shadow maps store the distance to the light (metres) per texel; a point light has six cube
// faces side by side in one image, a spot light one perspective face. Visibility is PCSS-style:
// a blocker search over a fixed Vogel disk estimates the penumbra from source_size (radius, m),
// then PCF over a fixed disk of that angular radius. Bias (see Visibility): a normal offset of
// the lookup point plus a bounded, one-sided receiver-plane term per tap, and a small distance
// bias for rasterisation rounding. All texel quantities are angles (radians), so they scale
// with the distance to the light. Loop: at most 16 + 32 taps per sample (each PCF tap fetches a
// 2x2 block, unrolled), fewer when super-sampled (InterleavedTaps), far below lavapipe's
// 65,535-iteration cut per invocation.
#include "common.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

struct ShadowView {
  mat4 view_proj[6];      // world -> clip per face (Vulkan clip space)
  mat4 inv_view_proj[6];  // clip -> world
  vec4 params;  // x = faces (1 or 6), y = resolution per face side, z = source radius (m),
                // w = angular size of one texel at the face centre (rad)
};

layout(set = 0, binding = 0, rgba32f) uniform readonly image2D g_position;
layout(set = 0, binding = 1, rgba32f) uniform readonly image2D g_normal;
layout(set = 0, binding = 2, rgba32f) uniform image2D radiance;  // rgb, w = coverage
layout(set = 0, binding = 3, std430) readonly buffer Lights { GpuLight lights[]; };
layout(set = 0, binding = 4, r32f) uniform readonly image2D shadow_map;
layout(set = 0, binding = 5, std430) readonly buffer Views { ShadowView views[]; };

layout(push_constant) uniform Push {
  ivec2 size;
  ivec2 origin;     // this chunk's first sample in the model's G-buffer
  uint light;       // index into lights
  uint view;        // index into views
  uint accumulate;  // 0: overwrite
  int supersample;  // G-buffer samples per texel per axis (tap interleaving, common.glsl)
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
const float kDistanceBias = 0.1;      // texels (as distance at the receiver)
const float kNothing = 1e30;          // stored where no caster was drawn

vec3 g_light;  // light position (world)
vec4 g_params;  // views[pc.view].params; the matrices are read from the buffer per tap (copying
                // the whole 784-byte view into every invocation was a large share of its cost)
Taps g_search, g_filter;  // this sample's share of the two disks

// Face of direction w (from the light): cube faces by major axis (+X -X +Y -Y +Z -Z), matching
// the frusta PlanShadow builds; a spot light has one face.
int FaceOf(vec3 w) {
  if (g_params.x < 1.5) return 0;
  const vec3 a = abs(w);
  if (a.x >= a.y && a.x >= a.z) return w.x > 0.0 ? 0 : 1;
  if (a.y >= a.z) return w.y > 0.0 ? 2 : 3;
  return w.z > 0.0 ? 4 : 5;
}

// The stored caster distance (metres) in direction w from the light, negative where the caster
// is BLEND (shadow.frag); kNothing outside the map (a spot light's frustum).
float Stored(vec3 w) {
  const int face = FaceOf(w);
  const vec4 clip = views[pc.view].view_proj[face] * vec4(g_light + w, 1.0);
  if (clip.w <= 0.0) return kNothing;
  const vec2 ndc = clip.xy / clip.w;
  if (any(greaterThan(abs(ndc), vec2(1.0)))) return kNothing;
  const int res = int(g_params.y);
  const ivec2 texel = clamp(ivec2(floor((ndc * 0.5 + 0.5) * float(res))), ivec2(0), ivec2(res - 1));
  return imageLoad(shadow_map, ivec2(face * res + texel.x, texel.y)).r;
}

// Whether direction w is lit against `reference` (m): 0 or 1 from its own texel, except where
// the even-aligned 2x2 block holding it (one period of the BLEND casters' ordered pattern in
// shadow.frag) has a BLEND texel (stored negative): then the lit fraction of the whole block
// (0, 1/4, ..., 1), so a tap on a BLEND caster passes 1 - alpha instead of dither noise.
// Opaque casters keep single-texel taps (no acne from the block's extent).
float Lit(vec3 w, float reference) {
  const int face = FaceOf(w);
  const vec4 clip = views[pc.view].view_proj[face] * vec4(g_light + w, 1.0);
  if (clip.w <= 0.0) return 1.0;
  const vec2 ndc = clip.xy / clip.w;
  if (any(greaterThan(abs(ndc), vec2(1.0)))) return 1.0;
  const int res = int(g_params.y);
  const ivec2 texel = clamp(ivec2(floor((ndc * 0.5 + 0.5) * float(res))), ivec2(0), ivec2(res - 1));
  const ivec2 base = clamp(texel & ivec2(~1), ivec2(0), ivec2(res - 2));
  const ivec2 origin = ivec2(face * res, 0);
  vec4 s;  // the block, row-major
  s.x = imageLoad(shadow_map, origin + base).r;
  s.y = imageLoad(shadow_map, origin + base + ivec2(1, 0)).r;
  s.z = imageLoad(shadow_map, origin + base + ivec2(0, 1)).r;
  s.w = imageLoad(shadow_map, origin + base + ivec2(1, 1)).r;
  if (any(lessThan(s, vec4(0.0)))) {
    return dot(vec4(greaterThanEqual(abs(s), vec4(reference))), vec4(0.25));
  }
  const ivec2 q = texel - base;  // which of the four is the tap's own texel
  const float own = q.y == 0 ? (q.x == 0 ? s.x : s.y) : (q.x == 0 ? s.z : s.w);
  return own >= reference ? 1.0 : 0.0;
}

vec3 DiskDirection(vec3 w0, vec3 t, vec3 b, uint k, uint count, float radius) {
  const float r = radius * sqrt((float(k) + 0.5) / float(count));
  const float phi = float(k) * kGoldenAngle;
  return normalize(w0 + r * (cos(phi) * t + sin(phi) * b));
}

// Fraction of the light visible from receiver x (normal n).
float Visibility(vec3 x, vec3 n) {
  const float texel = g_params.w;  // radians
  const float source = g_params.z;
  const vec3 w_x = normalize(x - g_light);
  const vec3 helper = abs(w_x.y) < 0.9 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0);
  const vec3 t = normalize(cross(helper, w_x));
  const vec3 b = cross(w_x, t);
  const float d = length(x - g_light);
  float radius = kMinFilterTexels * texel;
  if (source > 0.0) {
    // Blockers at distance db shadow this receiver within angle source * (1/db - 1/d); the
    // search allows them down to d / 4. A tap counts when it is nearer than the receiver by
    // more than its lateral offset (so the receiver's own surface rarely counts). Finding none
    // only means no penumbra: the hard-edged PCF below still decides.
    const float search = min(3.0 * source / d, kMaxFilterTexels * texel);
    const vec3 x_search = x + n * ((kMinFilterTexels + kOffsetMargin) * texel * d);
    const vec3 w0 = normalize(x_search - g_light);
    const float reference = length(x_search - g_light) - kDistanceBias * texel * d;
    float sum = 0.0, found = 0.0;
    for (uint k = 0u; k < g_search.count; ++k) {
      const uint i = TapIndex(g_search, k);
      const float r = search * sqrt((float(i) + 0.5) / float(g_search.total));
      const float stored = abs(Stored(DiskDirection(w0, t, b, i, g_search.total, search)));
      if (stored < reference - r * d) {
        sum += stored;
        found += 1.0;
      }
    }
    if (found > 0.0) {
      const float db = max(sum / found, 1e-3);
      radius = clamp(source * max(d - db, 0.0) / (db * d), radius, kMaxFilterTexels * texel);
    }
  }
  // Bias. The lookup point is lifted off the surface along n, and each tap's reference
  // follows the receiver plane where it rises towards the light, but by at most the tap's
  // lateral offset (a 45-degree rise): steeper rises are covered by the lift instead, which
  // must then reach radius * (sin - cos) of the incidence angle. So a lit plane never shadows
  // itself at any slope; an occluder just above a grazing receiver (an inner corner) is not
  // looked past; and a neighbouring surface met at a concave corner is judged from the lifted
  // point, which sees past it.
  const float cos_incidence = clamp(dot(n, -w_x), 0.0, 1.0);
  const float sin_incidence = sqrt(1.0 - cos_incidence * cos_incidence);
  const float offset =
      radius * max(sin_incidence - cos_incidence, 0.0) + kOffsetMargin * texel;  // radians
  const vec3 lookup = x + n * (offset * d);
  const vec3 w0 = normalize(lookup - g_light);
  const float centre = length(lookup - g_light);
  const float plane = dot(n, lookup - g_light);  // < 0: the plane faces the light
  float lit = 0.0;
  for (uint k = 0u; k < g_filter.count; ++k) {
    const uint i = TapIndex(g_filter, k);
    const vec3 w = DiskDirection(w0, t, b, i, g_filter.total, radius);
    const float lateral = radius * sqrt((float(i) + 0.5) / float(g_filter.total)) * centre;
    const float dn = dot(n, w);
    const float rise = dn < -1e-4 ? clamp(plane / dn - centre, -lateral, 0.0) : 0.0;
    const float reference = centre + rise - kDistanceBias * texel * d;
    lit += Lit(w, reference);
  }
  return lit / float(g_filter.count);
}

void main() {
  const ivec2 p = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(p, pc.size))) return;
  const vec4 position = imageLoad(g_position, p);
  vec3 sum = pc.accumulate != 0u ? imageLoad(radiance, p).rgb : vec3(0.0);
  if (position.w > 0.0) {
    const GpuLight light = lights[pc.light];
    g_params = views[pc.view].params;
    g_light = light.position_type.xyz;
    g_search = InterleavedTaps(kSearchTaps, pc.origin + p, pc.supersample, kSearchStride);
    g_filter = InterleavedTaps(kFilterTaps, pc.origin + p, pc.supersample, 64u);
    const vec3 n = imageLoad(g_normal, p).xyz;
    vec3 to_light;
    const vec3 unshadowed = LightRadiance(light, position.xyz, n, to_light);
    if (any(greaterThan(unshadowed, vec3(0.0)))) sum += unshadowed * Visibility(position.xyz, n);
  }
  imageStore(radiance, p, vec4(sum, position.w));
}
