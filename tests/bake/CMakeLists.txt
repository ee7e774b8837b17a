# Tests: see tests/CMakeLists.txt for cloudgi_test().
cloudgi_test(bake_unit_test LABELS unit SOURCES bake_unit_test.cc
             LIBS cloudgi_bake cloudgi_gpu)
cloudgi_test(far_field_test LABELS unit SOURCES far_field_test.cc LIBS cloudgi_bake)
cloudgi_test(bake_gpu_test LABELS gpu SOURCES bake_gpu_test.cc
             LIBS cloudgi_bake cloudgi_gpu)
cloudgi_test(supersample_gpu_test LABELS gpu SOURCES supersample_gpu_test.cc
             LIBS cloudgi_bake cloudgi_gpu absl::strings)
cloudgi_test(gbuffer_test LABELS gpu SOURCES gbuffer_test.cc
             LIBS cloudgi_bake cloudgi_gpu)
cloudgi_test(uv_overlap_test LABELS unit SOURCES uv_overlap_test.cc
             LIBS cloudgi_bake cloudgi_common absl::strings)
target_compile_definitions(uv_overlap_test PRIVATE
  CLOUDGI_KHRONOS_DIR="${PROJECT_SOURCE_DIR}/../shared/scenes/khronos")
cloudgi_test(shadow_gpu_test LABELS gpu SOURCES shadow_gpu_test.cc
             LIBS cloudgi_bake cloudgi_gpu absl::strings)
cloudgi_test(shadow_plan_test LABELS unit SOURCES shadow_plan_test.cc
             LIBS cloudgi_bake glm::glm)
cloudgi_test(seam_test LABELS unit SOURCES seam_test.cc LIBS cloudgi_bake absl::strings)
cloudgi_test(lightmap_spill_test LABELS unit SOURCES lightmap_spill_test.cc LIBS cloudgi_bake)
cloudgi_test(surfel_cache_test LABELS unit SOURCES surfel_cache_test.cc LIBS cloudgi_bake)
cloudgi_test(mesh_source_test LABELS unit SOURCES mesh_source_test.cc LIBS cloudgi_bake)
cloudgi_test(indirect_test LABELS gpu SOURCES indirect_test.cc
             LIBS cloudgi_bake cloudgi_gpu cloudgi_common)
target_compile_definitions(indirect_test PRIVATE CLOUDGI_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
cloudgi_test(sun_shadow_gpu_test LABELS gpu SOURCES sun_shadow_gpu_test.cc
             LIBS cloudgi_bake cloudgi_gpu absl::strings)
cloudgi_test(seam_gpu_test LABELS gpu SOURCES seam_gpu_test.cc LIBS cloudgi_bake absl::strings)
cloudgi_test(alpha_shadow_gpu_test LABELS gpu SOURCES alpha_shadow_gpu_test.cc
             LIBS cloudgi_bake cloudgi_gpu cloudgi_common absl::strings)

# Issue 4's brute-force reference for indirect light: a CPU path tracer over the Cornell box's
# triangles (~35 s on 2 cores), relative RMSE of the baked indirect light <= 10 %.
cloudgi_test(indirect_reference_test LABELS gpu SOURCES indirect_reference_test.cc
             LIBS cloudgi_bake cloudgi_common)
target_compile_definitions(indirect_reference_test PRIVATE
                           CLOUDGI_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Tiled indirect light against the single-tile bake, on the benchmark's procedural level.
if(CLOUDGI_BUILD_BENCH)  # the level comes from bench/city_scene
  cloudgi_test(tiles_gpu_test LABELS gpu SOURCES tiles_gpu_test.cc
               LIBS cloudgi_bake cloudgi_bench_scene)
  cloudgi_test(incremental_gpu_test LABELS gpu SOURCES incremental_gpu_test.cc
               LIBS cloudgi_bake cloudgi_bench_scene)
endif()

# The plan and its memory budget (CPU), on the procedural city of examples/city.
cloudgi_test(memory_plan_test LABELS unit SOURCES memory_plan_test.cc
             LIBS cloudgi_bake cloudgi_city cloudgi_common)
