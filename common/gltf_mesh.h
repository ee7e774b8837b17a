// One glTF mesh (all its triangle primitives) -> MeshData. Internal to the glTF import.
#ifndef CLOUDGI_COMMON_GLTF_MESH_H_
#define CLOUDGI_COMMON_GLTF_MESH_H_

#include <tiny_gltf.h>

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/mesh_blob.h"

namespace cloudgi::gltf {

// The mesh's name, or "mesh<index>" when it has none.
std::string MeshName(const tinygltf::Model& model, int mesh_index);

struct ImportedMesh {
  MeshData mesh;  // one MeshPrimitiveRange per glTF primitive, in order
  // Empty if every primitive has TEXCOORD_1; else the error text naming the first that lacks it
  // (the caller decides whether that is an error, after everything else imported).
  std::string missing_lightmap_uv;
};

// Converts every primitive of mesh `mesh_index`: TRIANGLES, TRIANGLE_STRIP and TRIANGLE_FAN
// become triangle lists (indexed or not); other modes are an error. A primitive without NORMAL
// gets area-weighted vertex normals only if another primitive of the mesh has normals (a
// MeshData has normals for all vertices or none); a missing TEXCOORD_0/1 is zeros under the
// same rule. Errors start with `file` and name the mesh and primitive.
absl::StatusOr<ImportedMesh> ImportMesh(const tinygltf::Model& model, int mesh_index,
                                        absl::string_view file);

}  // namespace cloudgi::gltf

#endif  // CLOUDGI_COMMON_GLTF_MESH_H_
