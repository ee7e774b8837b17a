# Tests: see tests/CMakeLists.txt for cloudgi_test().
cloudgi_test(city_test LABELS unit SOURCES city_test.cc
             LIBS cloudgi_city cloudgi_gltf_writer cloudgi_procedural cloudgi_bake cloudgi_common
                  nlohmann_json::nlohmann_json)
