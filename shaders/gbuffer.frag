#version 450
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

CLOUDGI_GBUFFER_DRAW_BLOCK
layout(set = 0, binding = 1) uniform sampler2D base_color_texture;  // *_SRGB: samples are linear
layout(set = 0, binding = 2) uniform sampler2D emissive_texture;

layout(location = 0) in vec3 in_world_position;
layout(location = 1) in vec3 in_world_normal;
layout(location = 2) in vec2 in_uv0;
layout(location = 3) in vec2 in_uv1;

layout(location = 0) out vec4 out_position;  // world xyz (metres), w = coverage (1)
layout(location = 1) out vec4 out_normal;    // unit world normal
layout(location = 2) out vec4 out_albedo;    // linear rgb, alpha
layout(location = 3) out vec4 out_emission;  // linear rgb, cd/m^2

void main() {
  vec4 albedo = draw.base_color;
  if (draw.textures.x != 0) {
    albedo *= texture(base_color_texture, draw.textures.y == 0 ? in_uv0 : in_uv1);
  }
  vec3 emission = draw.emissive.rgb;
  if (draw.textures.z != 0) {
    emission *= texture(emissive_texture, draw.textures.w == 0 ? in_uv0 : in_uv1).rgb;
  }
  const float len = length(in_world_normal);
  out_position = vec4(in_world_position, 1.0);
  out_normal = vec4(len > 0.0 ? in_world_normal / len : vec3(0.0), 0.0);
  out_albedo = albedo;
  out_emission = vec4(emission, 0.0);
}
