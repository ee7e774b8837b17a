// Mesh blob: the binary form of a model's geometry (design §2). Little-endian, versioned.
//
// Layout (all little-endian):
//   char[8] magic "CGIMESH\0", u32 version (=1), u32 vertex_count, u32 index_count,
//   u32 primitive_count, u32 flags (bit0 normals, bit1 uv0, bit2 uv1),
//   f32 positions[vertex_count*3], [f32 normals[vertex_count*3]], [f32 uv0[vertex_count*2]],
//   [f32 uv1[vertex_count*2]], u32 indices[index_count],
//   primitive_count x {u32 first_index, u32 index_count}.
// Positions and normals are object space; uv0 is the material UV, uv1 the lightmap UV (glTF
// convention: origin top-left, v down).
#ifndef CLOUDGI_COMMON_MESH_BLOB_H_
#define CLOUDGI_COMMON_MESH_BLOB_H_

#include <cstdint>
#include <string>
#include "absl/strings/string_view.h"
#include <vector>

#include <glm/glm.hpp>

#include "absl/status/statusor.h"

namespace cloudgi {

struct MeshPrimitiveRange {
  uint32_t first_index = 0;  // into MeshData::indices, a multiple of 3
  uint32_t index_count = 0;  // a multiple of 3 (triangle lists only)
};

struct MeshData {
  std::vector<glm::vec3> positions;
  std::vector<glm::vec3> normals;  // empty or one per vertex
  std::vector<glm::vec2> uv0;      // empty or one per vertex
  std::vector<glm::vec2> uv1;      // empty or one per vertex (lightmap UV)
  std::vector<uint32_t> indices;   // triangle list
  std::vector<MeshPrimitiveRange> primitives;
};

// Upper bounds on what a mesh blob may declare, checked before anything is allocated.
inline constexpr uint32_t kMaxMeshVertices = 1u << 24;
inline constexpr uint32_t kMaxMeshIndices = 3u << 24;
inline constexpr uint32_t kMaxMeshPrimitives = 1u << 16;

std::string EncodeMesh(const MeshData& mesh);
// Validates sizes, index ranges, primitive ranges and finiteness; the error names `what`.
absl::StatusOr<MeshData> DecodeMesh(absl::string_view bytes, absl::string_view what = "mesh");
// Structural checks shared by the encoder's callers and the decoder.
absl::Status ValidateMesh(const MeshData& mesh, absl::string_view what);

}  // namespace cloudgi

#endif  // CLOUDGI_COMMON_MESH_BLOB_H_
