#version 450
// Writes the distance (metres) of the nearest caster: Euclidean from a point or spot light, or
// for a sun (orthographic map) along the sun's direction from a plane through pc.light.xyz. The
// depth test uses the same linear distance / far (not the projective z), so ordering near
// contacts is as precise as R32F distance itself.
// Alpha (glTF): MASK casters are cut where base colour alpha x texture alpha < cutoff; BLEND
// casters write only where alpha exceeds the 2x2 ordered threshold of this shadow texel
// (0.5/4, 1.5/4, 2.5/4, 3.5/4 by pixel position), so a PCF/down-sampling average over a 2x2
// block transmits 1 - alpha, quantised to quarters. BLEND texels store -distance (the depth
// test still orders by +distance): readers take abs(), and point/spot PCF evaluates a tap that
// lands on one over its whole 2x2 block.
layout(location = 0) in vec3 in_world;
layout(location = 1) in vec2 in_uv;

layout(set = 0, binding = 0) uniform sampler2D base_color_texture;  // *_SRGB: alpha is linear

layout(push_constant) uniform Push {
  mat4 view_proj;
  vec4 light;     // xyz = light position / sun plane origin, w = far distance (metres)
  vec4 sun;       // xyz = sun travel direction, w = 1: planar distance
  vec4 material;  // alpha factor, mode (0 opaque, 1 MASK, 2 BLEND), cutoff, textured
}
pc;

layout(location = 0) out float out_distance;

void main() {
  const int mode = int(pc.material.y + 0.5);
  if (mode != 0) {
    float alpha = pc.material.x;
    if (pc.material.w > 0.5) alpha *= texture(base_color_texture, in_uv).a;
    if (mode == 1 && alpha < pc.material.z) discard;
    if (mode == 2) {
      // 2x2 Bayer order: (0,0) 0, (1,1) 1, (1,0) 2, (0,1) 3 -> thresholds (k + 0.5) / 4.
      const ivec2 q = ivec2(gl_FragCoord.xy) & 1;
      const float k = q.x == q.y ? float(q.x) : 2.0 + float(q.y);
      if (alpha <= (k + 0.5) / 4.0) discard;
    }
  }
  const vec3 r = in_world - pc.light.xyz;
  const float d = pc.sun.w > 0.5 ? dot(r, pc.sun.xyz) : length(r);
  // BLEND texels are marked by their sign, so PCF can average a whole 2x2 pattern block there.
  out_distance = mode == 2 ? -d : d;
  gl_FragDepth = clamp(d / pc.light.w, 0.0, 1.0);
}
