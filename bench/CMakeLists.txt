# Benchmarks (JSON on stdout, never timed tests). docs/benchmarks.md says how to run them.
add_library(cloudgi_bench_scene STATIC city_scene.cc)
target_include_directories(cloudgi_bench_scene PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cloudgi_bench_scene PUBLIC cloudgi_bake cloudgi_common
                      PRIVATE cloudgi_procedural cloudgi_warnings absl::strings absl::str_format)

# Child processes, peak RSS and machine facts, shared by every benchmark binary.
add_library(cloudgi_bench_runner STATIC child_runner.cc rss_stages.cc)
target_include_directories(cloudgi_bench_runner PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cloudgi_bench_runner PUBLIC nlohmann_json::nlohmann_json
                      PRIVATE cloudgi_warnings absl::strings absl::str_format)

add_executable(bench_direct_lights direct_lights.cc)
target_compile_definitions(bench_direct_lights PRIVATE
                           CLOUDGI_BAKER_VERSION="${CLOUDGI_BAKER_VERSION}")
target_link_libraries(bench_direct_lights PRIVATE cloudgi_bench_scene cloudgi_bench_runner
                      cloudgi_warnings absl::strings nlohmann_json::nlohmann_json)

if(CLOUDGI_BUILD_TESTS)
  cloudgi_test(city_scene_test LABELS unit SOURCES city_scene_test.cc LIBS cloudgi_bench_scene)
  # Smoke run of the benchmark binary (--quick, a few seconds on lavapipe): checks the JSON, not
  # the timings.
  cloudgi_test(bench_direct_lights_smoke_test LABELS integration
               SOURCES direct_lights_smoke_test.cc
               LIBS cloudgi_bench_runner nlohmann_json::nlohmann_json)
  target_compile_definitions(bench_direct_lights_smoke_test PRIVATE
                             BENCH_BINARY="$<TARGET_FILE:bench_direct_lights>")
  add_dependencies(bench_direct_lights_smoke_test bench_direct_lights)
endif()

# Indirect light on the Cornell box at several lightmap resolutions (issue 4).
add_executable(bench_indirect indirect.cc)
target_compile_definitions(bench_indirect PRIVATE CLOUDGI_BAKER_VERSION="${CLOUDGI_BAKER_VERSION}"
                           CLOUDGI_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(bench_indirect PRIVATE cloudgi_bake cloudgi_common cloudgi_bench_runner
                      cloudgi_warnings absl::strings nlohmann_json::nlohmann_json)

if(CLOUDGI_BUILD_TESTS)
  # Smoke run (--quick: 16² and 32² per model, 1 bounce, a few seconds on lavapipe): checks the
  # JSON and that surfels grow with the resolution, not the timings.
  cloudgi_test(bench_indirect_smoke_test LABELS integration
               SOURCES indirect_smoke_test.cc
               LIBS cloudgi_bench_runner nlohmann_json::nlohmann_json)
  target_compile_definitions(bench_indirect_smoke_test PRIVATE
                             BENCH_BINARY="$<TARGET_FILE:bench_indirect>")
  add_dependencies(bench_indirect_smoke_test bench_indirect)
endif()

# Tiled bakes of the procedural city (examples/city) at several world sizes (issue 5).
add_executable(bench_tiles tiles.cc tiles_summary.cc worker_job.cc)
target_compile_definitions(bench_tiles PRIVATE CLOUDGI_BAKER_VERSION="${CLOUDGI_BAKER_VERSION}")
target_link_libraries(bench_tiles PRIVATE cloudgi_city cloudgi_bake cloudgi_common cloudgi_store
                      cloudgi_worker_lib cloudgi_bench_runner cloudgi_warnings absl::strings
                      nlohmann_json::nlohmann_json)

if(CLOUDGI_BUILD_TESTS)
  # Smoke run (--quick: a 60 m city, 16 m tiles, 1 bounce, a few seconds on lavapipe): checks
  # the JSON and the plan (several tiles, estimates), not the timings.
  cloudgi_test(bench_tiles_smoke_test LABELS integration
               SOURCES tiles_smoke_test.cc
               LIBS cloudgi_bench_runner nlohmann_json::nlohmann_json)
  target_compile_definitions(bench_tiles_smoke_test PRIVATE
                             BENCH_BINARY="$<TARGET_FILE:bench_tiles>")
  add_dependencies(bench_tiles_smoke_test bench_tiles)
endif()

# Incremental bakes through the client and an embedded server (issue 6): a 100-model level,
# one crate moved; time, models re-baked and bytes each way.
add_executable(bench_minpatch minpatch.cc)
target_compile_definitions(bench_minpatch PRIVATE CLOUDGI_BAKER_VERSION="${CLOUDGI_BAKER_VERSION}"
                           CLOUDGI_WORKER_PATH="$<TARGET_FILE:cloudgi-worker>")
target_link_libraries(bench_minpatch PRIVATE cloudgi_client cloudgi_service cloudgi_bench_scene
                      cloudgi_bench_runner cloudgi_warnings absl::strings absl::str_format
                      nlohmann_json::nlohmann_json)
add_dependencies(bench_minpatch cloudgi-worker)

if(CLOUDGI_BUILD_TESTS)
  # Smoke run (--quick: a 24-model level, 1 bounce, a few seconds on lavapipe): checks the JSON,
  # that the edit re-baked fewer models than the level holds and that the repeat was cached,
  # not the timings.
  cloudgi_test(bench_minpatch_smoke_test LABELS integration
               SOURCES minpatch_smoke_test.cc
               LIBS cloudgi_bench_runner nlohmann_json::nlohmann_json)
  target_compile_definitions(bench_minpatch_smoke_test PRIVATE
                             BENCH_BINARY="$<TARGET_FILE:bench_minpatch>")
  add_dependencies(bench_minpatch_smoke_test bench_minpatch)
endif()
