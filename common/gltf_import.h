// glTF 2.0 import (.gltf and .glb) into the plain scene structs plus the blobs they reference.
// Runs on the client (editor side). Coordinates: glTF's, metres, right-handed, +Y up.
#ifndef CLOUDGI_COMMON_GLTF_IMPORT_H_
#define CLOUDGI_COMMON_GLTF_IMPORT_H_

#include <map>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "absl/status/statusor.h"
#include "common/mesh_blob.h"
#include "common/scene.h"

namespace cloudgi {

struct ImportedCamera {
  std::string node;            // node path
  glm::mat4 world{1.0f};       // camera -> world (the camera looks down its -Z)
  bool perspective = true;
  float yfov = 0.8f;           // radians (perspective)
  float aspect = 0.0f;         // 0 = from the output image
  float xmag = 1.0f, ymag = 1.0f;  // orthographic half extents
  float znear = 0.01f, zfar = 1000.0f;
};

struct ImportedScene {
  Scene scene;
  // Every blob the scene references, by digest hash: mesh blobs (EncodeMesh) and encoded
  // PNG/JPEG texture bytes exactly as stored in the glTF.
  std::map<std::string, std::string> blobs;
  std::map<std::string, MeshData> meshes;  // decoded meshes by mesh digest hash (for previews)
  std::vector<ImportedCamera> cameras;     // in node order
};

struct ImportOptions {
  bool require_lightmap_uv = true;  // TEXCOORD_1 missing -> error naming mesh and primitive
};

// Loads `path`. External URIs resolve only inside the scene file's folder (no absolute paths,
// no "..", no symlinks out of it); data: URIs are fine. Errors name the file and the glTF item
// (mesh, primitive, accessor, node, material, light).
absl::StatusOr<ImportedScene> ImportGltf(const std::string& path,
                                         const ImportOptions& options = {});

}  // namespace cloudgi

#endif  // CLOUDGI_COMMON_GLTF_IMPORT_H_
