// Reading glTF accessors into flat arrays, with every byte range checked against its
// bufferView and buffer first, normalised integers converted, and sparse substitutions applied
// (tinygltf 2.7 parses sparse accessors but does not apply them). Internal to the glTF import.
#ifndef CLOUDGI_COMMON_GLTF_ACCESSORS_H_
#define CLOUDGI_COMMON_GLTF_ACCESSORS_H_

#include <tiny_gltf.h>

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace cloudgi::gltf {

// Most elements one accessor may declare (bounds what a file can make us allocate when an
// accessor has no bufferView and is all zeros).
inline constexpr uint64_t kMaxAccessorCount = uint64_t{1} << 26;

// Reads accessor `index` as floats, `components` (1..4) per element: `type` must match
// (TINYGLTF_TYPE_SCALAR/VEC2/VEC3/VEC4). Float components are copied; normalised integers map
// to [0,1] / [-1,1] as the glTF spec says; other integers convert to their value
// (KHR_mesh_quantization). Errors start with `what` and name the accessor.
absl::StatusOr<std::vector<float>> ReadFloatAccessor(const tinygltf::Model& model, int index,
                                                     int type, absl::string_view what);

// Reads a SCALAR accessor of unsigned bytes, shorts or ints (index data) as uint32.
absl::StatusOr<std::vector<uint32_t>> ReadIndexAccessor(const tinygltf::Model& model, int index,
                                                        absl::string_view what);

}  // namespace cloudgi::gltf

#endif  // CLOUDGI_COMMON_GLTF_ACCESSORS_H_
