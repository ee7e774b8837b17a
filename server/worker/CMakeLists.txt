# The daemon <-> worker line protocol (used by both sides).
add_library(cloudgi_worker_protocol STATIC protocol.cc)
target_link_libraries(cloudgi_worker_protocol
  PUBLIC cloudgi_common absl::status absl::strings absl::str_format
  PRIVATE cloudgi_warnings)

# The worker's logic, as a library so tests can drive it in-process.
add_library(cloudgi_worker_lib STATIC worker.cc)
# The build's name salts the derived-data cache's keys.
target_compile_definitions(cloudgi_worker_lib PRIVATE
  CLOUDGI_BAKER_VERSION="${CLOUDGI_BAKER_VERSION}")
target_include_directories(cloudgi_worker_lib PRIVATE ${PROJECT_BINARY_DIR}/generated)
add_dependencies(cloudgi_worker_lib cloudgi_baker_hash)
target_link_libraries(cloudgi_worker_lib
  PUBLIC cloudgi_bake cloudgi_store cloudgi_convert cloudgi_worker_protocol
  PRIVATE cloudgi_warnings)

# Lives in <build>/server/worker/ so EmbeddedServer finds it from build/client/ and
# build/server/ alike (<exe dir>/../server/worker/cloudgi-worker).
add_executable(cloudgi-worker main.cc)
target_link_libraries(cloudgi-worker PRIVATE cloudgi_worker_lib cloudgi_warnings)
