# Test helper: cloudgi_test(<name> LABELS <label> SOURCES <files> LIBS <libs>). One label per
# target: gtest_discover_tests flattens a label list into its property list.
function(cloudgi_test name)
  cmake_parse_arguments(T "" "TIMEOUT" "LABELS;SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main GTest::gmock
                        cloudgi_warnings)
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 600)
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS "${T_LABELS}" TIMEOUT ${T_TIMEOUT}
                       DISCOVERY_TIMEOUT 60)
endfunction()

add_subdirectory(common)
add_subdirectory(bake)
add_subdirectory(service)
add_subdirectory(client)
add_subdirectory(octree)
add_subdirectory(gpu)
add_subdirectory(examples)
