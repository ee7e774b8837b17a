cmake_minimum_required(VERSION 3.25)
project(cloudgi VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(CLOUDGI_WERROR "Treat warnings as errors (CI)" OFF)
option(CLOUDGI_BUILD_TESTS "Build tests" ON)
option(CLOUDGI_BUILD_BENCH "Build benchmarks" ON)

find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
find_package(absl CONFIG REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(Vulkan REQUIRED)
find_package(glslang CONFIG REQUIRED)
find_package(TinyGLTF CONFIG REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(glm CONFIG REQUIRED)
# OpenImageIO's CMake config points at a missing opencv include dir on Debian 12.
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
find_program(GLSLANG_VALIDATOR glslangValidator REQUIRED)

# Warnings for our own code only; generated protobuf code gets none of these.
add_library(cloudgi_warnings INTERFACE)
target_compile_options(cloudgi_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
                       -Wno-unused-parameter -Wno-missing-field-initializers)
if(CLOUDGI_WERROR)
  target_compile_options(cloudgi_warnings INTERFACE -Werror)
endif()

# Baker version: part of every action key, so changing the bake invalidates caches. The
# name is bumped by hand; the source hash (cmake/BakerSourceHash.cmake, regenerated at build
# time) changes with every edit of the baker's code or shaders, so an action cache never
# serves a bake of older code.
set(CLOUDGI_BAKER_VERSION "0.2.0")
file(GLOB_RECURSE CLOUDGI_BAKER_SOURCES CONFIGURE_DEPENDS
     ${PROJECT_SOURCE_DIR}/common/*.cc ${PROJECT_SOURCE_DIR}/common/*.h
     ${PROJECT_SOURCE_DIR}/server/bake/*.cc ${PROJECT_SOURCE_DIR}/server/bake/*.h
     ${PROJECT_SOURCE_DIR}/server/gpu/*.cc ${PROJECT_SOURCE_DIR}/server/gpu/*.h
     ${PROJECT_SOURCE_DIR}/shaders/*.comp ${PROJECT_SOURCE_DIR}/shaders/*.vert
     ${PROJECT_SOURCE_DIR}/shaders/*.frag ${PROJECT_SOURCE_DIR}/shaders/*.glsl)
list(SORT CLOUDGI_BAKER_SOURCES)
set(CLOUDGI_BAKER_FILE_LIST ${PROJECT_BINARY_DIR}/generated/baker_sources.txt)
file(WRITE ${CLOUDGI_BAKER_FILE_LIST} "${CLOUDGI_BAKER_SOURCES}")
set(CLOUDGI_BAKER_HASH_HEADER ${PROJECT_BINARY_DIR}/generated/cloudgi_baker_hash.h)
add_custom_command(
  OUTPUT ${CLOUDGI_BAKER_HASH_HEADER}
  COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} -DFILE_LIST=${CLOUDGI_BAKER_FILE_LIST}
          -DOUT=${CLOUDGI_BAKER_HASH_HEADER} -P ${PROJECT_SOURCE_DIR}/cmake/BakerSourceHash.cmake
  DEPENDS ${CLOUDGI_BAKER_SOURCES} ${PROJECT_SOURCE_DIR}/cmake/BakerSourceHash.cmake
  COMMENT "Hashing the baker's sources")
add_custom_target(cloudgi_baker_hash DEPENDS ${CLOUDGI_BAKER_HASH_HEADER})

include(cmake/Shaders.cmake)

add_subdirectory(proto)
add_subdirectory(common)
add_subdirectory(shaders)
add_subdirectory(server/gpu)
add_subdirectory(server/bake)
add_subdirectory(server/store)
add_subdirectory(server/service)
add_subdirectory(server/worker)
add_subdirectory(server)
add_subdirectory(client)
add_subdirectory(examples)

if(CLOUDGI_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(CLOUDGI_BUILD_BENCH)
  add_subdirectory(bench)
endif()
