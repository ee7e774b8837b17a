// Helpers for the glTF import tests: temporary folders, small hand-built glTF files, and
// world-space measurements of an imported scene.
#ifndef CLOUDGI_TESTS_COMMON_GLTF_TEST_UTIL_H_
#define CLOUDGI_TESTS_COMMON_GLTF_TEST_UTIL_H_

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "common/gltf_import.h"

namespace cloudgi::testing_util {

// A fresh folder under the test temp dir, removed when the object dies.
class TempDir {
 public:
  TempDir() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "cloudgi_gltf_XXXXXX").string();
    path_ = mkdtemp(tmpl.data());
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

inline void WriteFile(const std::filesystem::path& path, const std::string& bytes) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << bytes;
}

// 3 positions (VEC3 float) then 3 lightmap UVs (VEC2 float): 60 bytes.
inline std::string TriangleBuffer() {
  const float data[15] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0.1f, 0.1f, 0.9f, 0.1f, 0.1f, 0.9f};
  return std::string(reinterpret_cast<const char*>(data), sizeof(data));
}

// One node "tri" with mesh "Tri" (POSITION + TEXCOORD_1) over buffer 0; `buffer` holds the
// buffer object (its uri, or none for a .glb's BIN chunk).
inline nlohmann::json TriangleGltf(nlohmann::json buffer) {
  buffer["byteLength"] = 60;
  return {
      {"asset", {{"version", "2.0"}}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"mesh", 0}, {"name", "tri"}}}},
      {"meshes",
       {{{"name", "Tri"},
         {"primitives", {{{"attributes", {{"POSITION", 0}, {"TEXCOORD_1", 1}}}}}}}}},
      {"accessors",
       {{{"bufferView", 0}, {"componentType", 5126}, {"count", 3}, {"type", "VEC3"}},
        {{"bufferView", 1}, {"componentType", 5126}, {"count", 3}, {"type", "VEC2"}}}},
      {"bufferViews",
       {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", 36}},
        {{"buffer", 0}, {"byteOffset", 36}, {"byteLength", 24}}}},
      {"buffers", {buffer}},
  };
}

// A .glb: 12-byte header, JSON chunk (space padded), BIN chunk (zero padded).
inline std::string MakeGlb(const std::string& json, const std::string& bin) {
  auto pad = [](std::string s, char c) {
    while (s.size() % 4 != 0) s += c;
    return s;
  };
  const std::string j = pad(json, ' '), b = pad(bin, '\0');
  auto u32 = [](uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); };
  const uint32_t total =
      12 + 8 + static_cast<uint32_t>(j.size()) + 8 + static_cast<uint32_t>(b.size());
  return "glTF" + u32(2) + u32(total) + u32(static_cast<uint32_t>(j.size())) + "JSON" + j +
         u32(static_cast<uint32_t>(b.size())) + std::string("BIN\0", 4) + b;
}

struct Bounds {
  glm::vec3 lo{1e30f}, hi{-1e30f};
};

// World-space bounds and triangle count over every model of the scene.
inline Bounds WorldBounds(const ImportedScene& s, size_t* triangles) {
  Bounds b;
  *triangles = 0;
  for (const auto& [id, model] : s.scene.models) {
    const MeshData& mesh = s.meshes.at(model.mesh.hash);
    *triangles += mesh.indices.size() / 3;
    for (uint32_t i : mesh.indices) {
      const glm::vec3 p = glm::vec3(model.world * glm::vec4(mesh.positions[i], 1.0f));
      b.lo = glm::min(b.lo, p);
      b.hi = glm::max(b.hi, p);
    }
  }
  return b;
}

}  // namespace cloudgi::testing_util

#endif  // CLOUDGI_TESTS_COMMON_GLTF_TEST_UTIL_H_
