# Proto <-> struct conversion: shared by the client, the services and the worker.
add_library(cloudgi_convert STATIC convert.cc)
target_link_libraries(cloudgi_convert
  PUBLIC cloudgi_proto cloudgi_common absl::status absl::statusor
  PRIVATE cloudgi_warnings)

# gRPC services, bake job runner (worker children) and the in-process EmbeddedServer.
add_library(cloudgi_service STATIC
  bake_service.cc
  blob_service.cc
  child_process.cc
  embedded.cc
  grpc_status.cc
  job.cc
  job_runner.cc
  scene_service.cc
  services.cc
)
target_compile_definitions(cloudgi_service PRIVATE
  CLOUDGI_BAKER_VERSION="${CLOUDGI_BAKER_VERSION}")
target_include_directories(cloudgi_service PRIVATE ${PROJECT_BINARY_DIR}/generated)
add_dependencies(cloudgi_service cloudgi_baker_hash)
target_link_libraries(cloudgi_service
  PUBLIC cloudgi_convert cloudgi_store cloudgi_worker_protocol cloudgi_proto gRPC::grpc++
  PRIVATE cloudgi_warnings)
# The reflection plugin registers itself from a static initialiser: keep it linked.
target_link_libraries(cloudgi_service PUBLIC
  "-Wl,--no-as-needed" gRPC::grpc++_reflection "-Wl,--as-needed")
