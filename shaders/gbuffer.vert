#version 450
#extension GL_GOOGLE_include_directive : require
// Rasterises a model in TEXCOORD_1 space: clip.xy = uv1 * 2 - 1, so uv1 v = 0 lands on
// framebuffer row 0 (= lightmap row 0, the top; design §4) and texel (x, y) is shaded at
// uv ((x + 0.5) / w, (y + 0.5) / h).
#include "common.glsl"

layout(location = 0) in vec3 in_position;  // object space
layout(location = 1) in vec3 in_normal;    // object space (face normal if the mesh had none)
layout(location = 2) in vec2 in_uv0;
layout(location = 3) in vec2 in_uv1;

CLOUDGI_GBUFFER_DRAW_BLOCK

layout(location = 0) out vec3 out_world_position;
layout(location = 1) out vec3 out_world_normal;
layout(location = 2) out vec2 out_uv0;
layout(location = 3) out vec2 out_uv1;

void main() {
  out_world_position = (draw.world * vec4(in_position, 1.0)).xyz;
  out_world_normal = mat3(draw.normal_matrix) * in_normal;
  out_uv0 = in_uv0;
  out_uv1 = in_uv1;
  gl_Position = vec4(in_uv1 * 2.0 - 1.0, 0.0, 1.0);
}
