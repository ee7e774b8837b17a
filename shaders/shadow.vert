#version 450
// Shadow map pass (issue 3): casters' world-space triangle corners into one face of a light's
// distance map. The face's view-projection (Vulkan clip space, z in [0, 1]) is a push constant.
layout(location = 0) in vec3 in_world;  // metres

layout(push_constant) uniform Push {
  mat4 view_proj;  // world -> clip of this face
  vec4 light;      // xyz = light position (world, metres), w = far distance (metres)
}
pc;

layout(location = 0) out vec3 out_world;

void main() {
  out_world = in_world;
  gl_Position = pc.view_proj * vec4(in_world, 1.0);
}
