#version 450
// Writes the Euclidean distance to the light (metres) of the nearest caster. The depth test
// uses the same linear distance / far (not the projective z), so ordering near contacts is as
// precise as R32F distance itself.
layout(location = 0) in vec3 in_world;

layout(push_constant) uniform Push {
  mat4 view_proj;
  vec4 light;  // xyz = light position, w = far distance (metres)
}
pc;

layout(location = 0) out float out_distance;

void main() {
  const float d = length(in_world - pc.light.xyz);
  out_distance = d;
  gl_FragDepth = clamp(d / pc.light.w, 0.0, 1.0);
}
