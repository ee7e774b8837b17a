cloudgi_test(common_test LABELS unit SOURCES blob_formats_test.cc LIBS cloudgi_common
             cloudgi_image_files)

# glTF import. The Khronos sample scenes live beside the repo (../shared/scenes/khronos) and are
# not copied in; those tests skip when the folder is absent.
cloudgi_test(gltf_import_test LABELS unit
  SOURCES gltf_import_test.cc gltf_security_test.cc gltf_features_test.cc cornell_box_test.cc
  LIBS cloudgi_common nlohmann_json::nlohmann_json absl::strings)
target_compile_definitions(gltf_import_test PRIVATE
  CLOUDGI_KHRONOS_DIR="${PROJECT_SOURCE_DIR}/../shared/scenes/khronos"
  CLOUDGI_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples")
