#version 450
// Shadow map pass (issue 3): casters' world-space triangle corners into one face of a light's
// distance map. The face's view-projection (Vulkan clip space, z in [0, 1]) is a push constant.
layout(location = 0) in vec3 in_world;  // metres
layout(location = 1) in vec2 in_uv;     // texcoord of the base colour texture

layout(push_constant) uniform Push {
  mat4 view_proj;  // world -> clip of this face
  vec4 light;      // xyz = light position / sun plane origin (world, m), w = far distance (m)
  vec4 sun;        // xyz = sun travel direction, w = 1: planar distance (sun), 0: Euclidean
  vec4 material;   // alpha factor, mode (0 opaque, 1 MASK, 2 BLEND), cutoff, textured
}
pc;

layout(location = 0) out vec3 out_world;
layout(location = 1) out vec2 out_uv;

void main() {
  out_world = in_world;
  out_uv = in_uv;
  gl_Position = pc.view_proj * vec4(in_world, 1.0);
}
