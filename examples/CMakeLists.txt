# Example scenes. make_cornell_box regenerates examples/cornell_box/cornell_box.gltf (committed).
# city/: make_city generates a procedural city of any size as .gltf + .bin (not committed).
add_executable(make_cornell_box cornell_box/make_cornell_box.cc)
target_include_directories(make_cornell_box PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(make_cornell_box PRIVATE cloudgi_warnings glm::glm nlohmann_json::nlohmann_json
                      absl::strings)
add_subdirectory(city)
