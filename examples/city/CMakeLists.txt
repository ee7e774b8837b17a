# Procedural scenes (issue 5): mesh helpers shared with bench/city_scene, the city generator, a
# BakeInput -> glTF writer and make_city, which writes a city as .gltf + .bin.
add_library(cloudgi_procedural STATIC procedural_mesh.cc)
target_include_directories(cloudgi_procedural PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cloudgi_procedural PUBLIC cloudgi_bake cloudgi_common glm::glm
                      PRIVATE cloudgi_warnings)

add_library(cloudgi_gltf_writer STATIC write_gltf.cc)
target_include_directories(cloudgi_gltf_writer PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cloudgi_gltf_writer PUBLIC cloudgi_bake cloudgi_common absl::statusor
                      PRIVATE cloudgi_warnings nlohmann_json::nlohmann_json absl::strings)

add_library(cloudgi_city STATIC city.cc)
target_include_directories(cloudgi_city PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cloudgi_city PUBLIC cloudgi_bake cloudgi_common absl::statusor
                      PRIVATE cloudgi_procedural cloudgi_warnings absl::strings
                              absl::str_format)

add_executable(make_city make_city.cc)
target_link_libraries(make_city PRIVATE cloudgi_city cloudgi_gltf_writer cloudgi_warnings
                      nlohmann_json::nlohmann_json absl::strings)
