// Small helpers for the glTF import: unique ids and typed reads of JSON `extras` members.
// Internal to the glTF import.
#ifndef CLOUDGI_COMMON_GLTF_VALUES_H_
#define CLOUDGI_COMMON_GLTF_VALUES_H_

#include <tiny_gltf.h>

#include <glm/glm.hpp>
#include <optional>
#include <set>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace cloudgi::gltf {

// `base`, or `base` + "#2", "#3", ... for the first that is not in `used`; adds it to `used`.
std::string MakeUnique(const std::string& base, std::set<std::string>* used);

// Optional members of a JSON object (`extras`, extension objects). Absent (or `obj` not an
// object) -> nullopt; present with the wrong type or a non-finite value -> INVALID_ARGUMENT
// naming `what` and the key.
absl::StatusOr<std::optional<double>> OptionalNumber(const tinygltf::Value& obj,
                                                     const std::string& key,
                                                     absl::string_view what);
absl::StatusOr<std::optional<bool>> OptionalBool(const tinygltf::Value& obj, const std::string& key,
                                                 absl::string_view what);
absl::StatusOr<std::optional<glm::vec3>> OptionalVec3(const tinygltf::Value& obj,
                                                      const std::string& key,
                                                      absl::string_view what);

// The extension object `name` of an ExtensionMap, or a null Value.
const tinygltf::Value& Extension(const tinygltf::ExtensionMap& extensions, const std::string& name);

}  // namespace cloudgi::gltf

#endif  // CLOUDGI_COMMON_GLTF_VALUES_H_
