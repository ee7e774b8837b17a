# The indirect-light octree (issue 4): GPU builder, CPU reference and SH helpers.
cloudgi_add_shaders(cloudgi_octree_shaders
  ${PROJECT_SOURCE_DIR}/shaders/octree/octree_keys.comp
  ${PROJECT_SOURCE_DIR}/shaders/octree/octree_scan_local.comp
  ${PROJECT_SOURCE_DIR}/shaders/octree/octree_scan_add.comp
  ${PROJECT_SOURCE_DIR}/shaders/octree/octree_radix_count.comp
  ${PROJECT_SOURCE_DIR}/shaders/octree/octree_radix_scatter.comp
  ${PROJECT_SOURCE_DIR}/shaders/octree/octree_unique.comp
  ${PROJECT_SOURCE_DIR}/shaders/octree/octree_compact.comp
  ${PROJECT_SOURCE_DIR}/shaders/octree/octree_leaf_max.comp
  ${PROJECT_SOURCE_DIR}/shaders/octree/octree_leaf_accum.comp
  ${PROJECT_SOURCE_DIR}/shaders/octree/octree_inner.comp
  ${PROJECT_SOURCE_DIR}/shaders/octree/gather_round.comp
  ${PROJECT_SOURCE_DIR}/shaders/octree/gather_resolve.comp
)

add_library(cloudgi_octree STATIC
  gather_cpu.cc
  gather_cut.cc
  gather_gpu.cc
  gather_prune.cc
  gather_setup.cc
  gpu_kernels.cc
  octree_cpu.cc
  octree_gpu.cc
  sh.cc
)
target_include_directories(cloudgi_octree PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cloudgi_octree
  PUBLIC cloudgi_gpu cloudgi_common absl::status absl::statusor glm::glm
  PRIVATE cloudgi_octree_shaders cloudgi_warnings absl::strings Threads::Threads)

# The build-time bench (bench/octree_build.cc) is declared here so bench/CMakeLists.txt stays
# with its owner.
if(CLOUDGI_BUILD_BENCH)
  add_executable(octree_build ${PROJECT_SOURCE_DIR}/bench/octree_build.cc)
  target_link_libraries(octree_build PRIVATE cloudgi_octree cloudgi_gpu cloudgi_warnings)
  add_executable(octree_gather ${PROJECT_SOURCE_DIR}/bench/octree_gather.cc)
  target_link_libraries(octree_gather PRIVATE cloudgi_octree cloudgi_gpu cloudgi_bench_runner
                        cloudgi_warnings)
endif()
