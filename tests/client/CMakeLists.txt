# Client tests: unit tests of the library pieces, and integration tests that run the built
# `cloudgi` binary (embedded mode) and `cloudgi-server` (remote mode).
cloudgi_test(client_test LABELS unit
  SOURCES cli_test.cc file_names_test.cc minpatch_test.cc output_files_test.cc preview_test.cc
          progress_test.cc sync_state_test.cc collector_test.cc
  LIBS cloudgi_client cloudgi_common nlohmann_json::nlohmann_json)

# The integration tests drive the real binaries; the embedded server finds cloudgi-worker in
# the build tree by itself.
cloudgi_test(client_integration_test LABELS integration TIMEOUT 900
  SOURCES cli_integration_test.cc
  LIBS cloudgi_common cloudgi_image_files nlohmann_json::nlohmann_json)
target_compile_definitions(client_integration_test PRIVATE
  CLOUDGI_BIN="$<TARGET_FILE:cloudgi>"
  CLOUDGI_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  CLOUDGI_KHRONOS_DIR="${PROJECT_SOURCE_DIR}/../shared/scenes/khronos")
add_dependencies(client_integration_test cloudgi)
foreach(dep cloudgi-worker cloudgi-server)
  if(TARGET ${dep})
    add_dependencies(client_integration_test ${dep})
  endif()
endforeach()
if(TARGET cloudgi-server)
  target_compile_definitions(client_integration_test PRIVATE
    CLOUDGI_SERVER_BIN="$<TARGET_FILE:cloudgi-server>")
endif()

# Client::Bake against a real server over a channel whose bake streams a client interceptor
# breaks: re-attach with WatchBake.
cloudgi_test(client_reattach_test LABELS integration SOURCES reattach_test.cc test_server.cc
  LIBS cloudgi_client cloudgi_service)
target_compile_definitions(client_reattach_test PRIVATE
  CLOUDGI_WORKER_PATH="$<TARGET_FILE:cloudgi-worker>")
add_dependencies(client_reattach_test cloudgi-worker)
