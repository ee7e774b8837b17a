# The client library (sync, bake, output files, preview) and the thin `cloudgi` CLI over it.
add_library(cloudgi_client STATIC
  cli.cc
  client_bake.cc
  client_sync.cc
  file_names.cc
  minpatch.cc
  output_files.cc
  preview.cc
  progress.cc
  raster.cc
  run_bake.cc
  sync_state.cc
)
target_include_directories(cloudgi_client PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cloudgi_client
  PUBLIC cloudgi_common cloudgi_image_files cloudgi_proto gRPC::grpc++ absl::status
         absl::statusor absl::strings absl::str_format glm::glm
  PRIVATE cloudgi_warnings cloudgi_convert cloudgi_service nlohmann_json::nlohmann_json)

add_executable(cloudgi main.cc)
target_link_libraries(cloudgi PRIVATE cloudgi_client cloudgi_warnings)
