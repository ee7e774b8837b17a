# Shared plain-C++ code: status macros, digests, scene structs, blob formats, glTF import,
# scene diff, image I/O. No protobuf here.
add_library(cloudgi_common STATIC
  digest.cc
  gltf_accessors.cc
  gltf_import.cc
  gltf_load.cc
  gltf_materials.cc
  gltf_mesh.cc
  gltf_values.cc
  image_io.cc
  lightmap.cc
  machine.cc
  mesh_blob.cc
)
target_include_directories(cloudgi_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cloudgi_common
  PUBLIC absl::status absl::statusor absl::strings glm::glm
  PRIVATE cloudgi_warnings OpenSSL::Crypto stb TinyGLTF::TinyGLTF
          nlohmann_json::nlohmann_json)

# The client's image files (OpenImageIO): not linked by the bake worker (image_files.h).
add_library(cloudgi_image_files STATIC image_files.cc)
target_include_directories(cloudgi_image_files PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cloudgi_image_files
  PUBLIC cloudgi_common absl::status absl::statusor
  PRIVATE cloudgi_warnings PkgConfig::OIIO absl::strings)
