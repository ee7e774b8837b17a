// The binary side of a glTF file being written (examples' generators): one buffer, its views
// and accessors. Header-only; nlohmann-json.
#ifndef CLOUDGI_EXAMPLES_GLTF_BUFFER_H_
#define CLOUDGI_EXAMPLES_GLTF_BUFFER_H_

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>

namespace cloudgi {

class GltfBuffer {
 public:
  // Appends `count` elements of `elem_size` bytes as a new view (starting 4-byte aligned, which
  // every glTF component type needs) and accessor; returns the accessor's index.
  int AddAccessor(const void* data, size_t count, size_t elem_size, const char* type,
                  int component_type, int target) {
    while (bytes_.size() % 4 != 0) bytes_.push_back('\0');
    views_.push_back({{"buffer", 0},
                      {"byteOffset", bytes_.size()},
                      {"byteLength", count * elem_size},
                      {"target", target}});
    bytes_.append(static_cast<const char*>(data), count * elem_size);
    accessors_.push_back({{"bufferView", views_.size() - 1},
                          {"componentType", component_type},
                          {"count", count},
                          {"type", type}});
    return static_cast<int>(accessors_.size()) - 1;
  }

  nlohmann::json& accessor(int index) { return accessors_[static_cast<size_t>(index)]; }
  const nlohmann::json& accessors() const { return accessors_; }
  const nlohmann::json& views() const { return views_; }
  const std::string& bytes() const { return bytes_; }

 private:
  std::string bytes_;
  nlohmann::json accessors_ = nlohmann::json::array(), views_ = nlohmann::json::array();
};

}  // namespace cloudgi

#endif  // CLOUDGI_EXAMPLES_GLTF_BUFFER_H_
