// glTF materials -> Material structs, with their textures kept as encoded PNG/JPEG blobs.
// Internal to the glTF import.
#ifndef CLOUDGI_COMMON_GLTF_MATERIALS_H_
#define CLOUDGI_COMMON_GLTF_MATERIALS_H_

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/gltf_load.h"
#include "common/scene.h"

namespace cloudgi::gltf {

// One id per material of the file, in order: its name made unique ("#2", "#3" for repeats),
// or "material<index>" when unnamed.
std::vector<std::string> MaterialIds(const tinygltf::Model& model);

// Converts material `index` under `id`. Each referenced texture's encoded image bytes are added
// to `blobs` by digest hash. Errors start with `file` and name the material and texture.
absl::StatusOr<Material> ImportMaterial(const LoadedModel& loaded, int index, const std::string& id,
                                        absl::string_view file,
                                        std::map<std::string, std::string>* blobs);

}  // namespace cloudgi::gltf

#endif  // CLOUDGI_COMMON_GLTF_MATERIALS_H_
