// Reading a glTF file into tinygltf's model, safely: external URIs resolve only inside the scene
// file's folder and images are kept encoded (PNG/JPEG bytes, not decoded). Internal to
// common/gltf_import.cc and its helpers.
#ifndef CLOUDGI_COMMON_GLTF_LOAD_H_
#define CLOUDGI_COMMON_GLTF_LOAD_H_

#include <tiny_gltf.h>

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"

namespace cloudgi::gltf {

// Largest scene file (.gltf or .glb) read, and largest external buffer or image file.
inline constexpr uint64_t kMaxGltfFileBytes = uint64_t{1} << 31;

struct LoadedModel {
  tinygltf::Model model;
  std::string warnings;  // tinygltf's, e.g. why an external image could not be read
};

// Loads `path` (.gltf JSON or .glb, told apart by the magic bytes). After success every
// tinygltf::Image whose bytes could be read holds them encoded in `image` with `as_is` set and
// `mimeType` "image/png" or "image/jpeg"; an image whose external file was missing has an empty
// `image` (tinygltf only warns). Errors name `path` and include tinygltf's errors and warnings.
absl::StatusOr<LoadedModel> LoadModel(const std::string& path);

}  // namespace cloudgi::gltf

#endif  // CLOUDGI_COMMON_GLTF_LOAD_H_
