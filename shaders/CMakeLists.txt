# GLSL -> SPIR-V at build time, embedded as cloudgi::spv::kSpv_<file>_<ext> (cmake/Shaders.cmake).
cloudgi_add_shaders(cloudgi_shaders
  gbuffer.vert
  gbuffer.frag
  direct.comp
  direct_shadowed.comp
  direct_masked.comp
  sun_mask.comp
  shadow.vert
  shadow.frag
  downsample.comp
  gutter_seed.comp
  gutter_jfa.comp
  gutter_resolve.comp
  add_indirect.comp
)
