# The baker (design §4): plain structs in, lightmaps out; passes record commands on cloudgi_gpu.
add_library(cloudgi_bake STATIC
  bake.cc
  bake_model.cc
  bake_record.cc
  change_bound.cc
  chunks.cc
  lightmap_spill.cc
  shadow_cache.cc
  surfel_cache.cc
  temp_file.cc
  shadow_maps.cc
  surfels.cc
  sun_shadow.cc
  sun_mask.cc
  direct_light_pass.cc
  far_field.cc
  parked_cloud.cc
  gbuffer_pass.cc
  gutter_pass.cc
  incremental.cc
  indirect.cc
  indirect_interpolate.cc
  indirect_solve.cc
  lights.cc
  memory_plan.cc
  mesh_source.cc
  seam_stitch.cc
  seams.cc
  tile_digest.cc
  tiles.cc
  uv_analysis.cc
  validate.cc
)
target_include_directories(cloudgi_bake PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cloudgi_bake
  PUBLIC cloudgi_common cloudgi_derived_cache absl::status absl::statusor glm::glm
  PRIVATE cloudgi_gpu cloudgi_shaders cloudgi_octree cloudgi_warnings absl::strings absl::str_format)
add_subdirectory(octree)
