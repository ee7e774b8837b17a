// Shared GLSL definitions (included by every shader).
#ifndef CLOUDGI_COMMON_GLSL
#define CLOUDGI_COMMON_GLSL
const float kPi = 3.14159265358979;

// Gutter seeds: a covered texel's own coordinates packed as (y << 16) | x, so comparing packed
// values orders texels row-major (the deterministic tie-break); kNoSeed = not found yet.
const uint kNoSeed = 0xFFFFFFFFu;
uint PackTexel(ivec2 p) { return (uint(p.y) << 16) | uint(p.x); }
ivec2 UnpackTexel(uint s) { return ivec2(int(s & 0xFFFFu), int(s >> 16)); }

// Super-sample tap interleaving (issue 3). With f x f G-buffer samples per texel, the shadow
// filters of one sample take every (f^2)-th tap of a Vogel disk f^2 times as large, starting at
// the sample's index inside its texel, so the down-sampled texel sees the whole disk while each
// sample pays 1/f^2 of it (with a floor of kMinTapsPerSample). `p` is the sample's coordinate
// in the whole model's G-buffer (chunks start on texel boundaries, so p % f is chunk-free).
const uint kMinTapsPerSample = 4u;
struct Taps {
  uint count;   // taps this sample evaluates
  uint first;   // index of its first tap on the big disk
  uint stride;  // f^2
  uint total;   // taps on the big disk
};
// `max_stride` caps the sharing (1 = every sample takes the whole disk).
Taps InterleavedTaps(uint taps_per_texel_sample, ivec2 p, int f, uint max_stride) {
  Taps t;
  t.stride = min(uint(f * f), max_stride);
  t.count = max(kMinTapsPerSample, taps_per_texel_sample / t.stride);
  t.first = uint((p.y % f) * f + (p.x % f)) % t.stride;
  t.total = t.count * t.stride;
  return t;
}
uint TapIndex(Taps t, uint k) { return t.first + k * t.stride; }

// Per-draw data of the G-buffer pass (std140; mirrored by GBufferDraw in gbuffer_pass.cc).
#define CLOUDGI_GBUFFER_DRAW_BLOCK                                                            \
  layout(set = 0, binding = 0, std140) uniform Draw {                                         \
    mat4 world;         /* object -> world, metres */                                         \
    mat4 normal_matrix; /* inverse-transpose of world (upper 3x3 used) */                     \
    vec4 base_color;    /* linear RGBA factor */                                              \
    vec4 emissive;      /* rgb = factor x emissive_strength */                                \
    ivec4 textures;     /* has base tex, base texcoord, has emissive tex, emissive texcoord */ \
  }                                                                                           \
  draw;

// A light as the direct-light shaders read it (std430; mirrored by GpuLight in lights.h).
struct GpuLight {
  vec4 position_type;    // world xyz (metres), w = 0 point, 1 spot, 2 directional
  vec4 direction_range;  // unit direction the light travels, w = range (0 = unbounded)
  vec4 color_intensity;  // linear rgb, w = cd (point/spot) or lux (directional)
  vec4 cone;             // x = cos(outer), y = cos(inner)
};

// Outgoing radiance (cd/m^2) of a white Lambertian texel at x (world, metres) with unit normal n
// from one light, unshadowed: E / pi * colour, with the glTF range window and spot falloff.
// `to_light` returns the unit direction from x towards the light.
vec3 LightRadiance(GpuLight light, vec3 x, vec3 n, out vec3 to_light) {
  const int type = int(light.position_type.w);
  const vec3 dir = light.direction_range.xyz;
  float e;  // irradiance at normal incidence, lux
  if (type == 2) {
    to_light = -dir;
    e = light.color_intensity.w;
  } else {
    const vec3 d = light.position_type.xyz - x;
    const float dist2 = max(dot(d, d), 1e-12);
    const float dist = sqrt(dist2);
    to_light = d / dist;
    e = light.color_intensity.w / dist2;
    const float range = light.direction_range.w;
    if (range > 0.0) {
      const float r = dist / range;
      const float window = clamp(1.0 - r * r * r * r, 0.0, 1.0);
      e *= window * window;
    }
    if (type == 1) {
      const float cd = dot(dir, -to_light);
      const float t = clamp((cd - light.cone.x) / max(1e-3, light.cone.y - light.cone.x), 0.0, 1.0);
      e *= t * t;
    }
  }
  const float cos_theta = max(dot(n, to_light), 0.0);
  return light.color_intensity.rgb * (e * cos_theta / kPi);
}
#endif
