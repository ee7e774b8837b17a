// Shared GLSL definitions (included by every shader).
#ifndef CLOUDGI_COMMON_GLSL
#define CLOUDGI_COMMON_GLSL
const float kPi = 3.14159265358979;

// Gutter seeds: a covered texel's own coordinates packed as (y << 16) | x, so comparing packed
// values orders texels row-major (the deterministic tie-break); kNoSeed = not found yet.
const uint kNoSeed = 0xFFFFFFFFu;
uint PackTexel(ivec2 p) { return (uint(p.y) << 16) | uint(p.x); }
ivec2 UnpackTexel(uint s) { return ivec2(int(s & 0xFFFFu), int(s >> 16)); }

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
#endif
