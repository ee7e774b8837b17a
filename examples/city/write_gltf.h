// Writes a BakeInput's scene as glTF 2.0 (`name.gltf` JSON + `name.bin` beside it) that
// common/gltf_import.h reads back to an equivalent Scene: the same model ids (root node names),
// world matrices, materials, lights, sky and meshes (same MeshData, so the same mesh digests).
//
// What the file holds, in the terms the importer reads:
//   - one root node per model: name = model id, `matrix` = model.world (column-major), `mesh`;
//     node extras lightmap_size / texel_density / casts_shadows / receives_gi where the model
//     differs from the defaults;
//   - one glTF mesh per distinct (mesh digest, model name, material ids): models sharing a mesh
//     share it (the mesh name is model.name). One primitive per MeshPrimitiveRange with
//     POSITION (min/max), NORMAL, TEXCOORD_0 and TEXCOORD_1 where the mesh has them and uint32
//     indices, each over the vertex range its indices use;
//   - materials: pbrMetallicRoughness baseColorFactor (metallic 0, roughness 1; the baker reads
//     only the colour), emissive factor and KHR_materials_emissive_strength, alpha mode, double
//     sided. The importer keeps only materials some primitive uses;
//   - one root node per light (name = light id, translation = position, rotation turning the
//     node's -Z, where glTF lights shine, onto Light.direction) with KHR_lights_punctual;
//     light extras "source_size" and "casts_shadows";
//   - scene extras "sky_radiance" (cd/m^2).
// Axes and units are glTF's and the scene's: metres, +Y up, linear colours, cd and lux.
#ifndef CLOUDGI_EXAMPLES_CITY_WRITE_GLTF_H_
#define CLOUDGI_EXAMPLES_CITY_WRITE_GLTF_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "server/bake/bake.h"

namespace cloudgi {

struct GltfWriteResult {
  std::string gltf_path, bin_path;
  int64_t gltf_bytes = 0, bin_bytes = 0;
  int nodes = 0;
  int meshes = 0;  // glTF meshes (shared by models with the same mesh, name and materials)
};

// Writes `input.scene` to `gltf_path` (its folder must exist) and the buffer to the same path
// with the extension replaced by ".bin", referenced by a relative URI. INVALID_ARGUMENT, before
// anything is written, when the scene cannot be written faithfully: a model's mesh or material
// is missing, a mesh has an empty primitive, a material has a texture (BakeInput keeps only
// decoded images), or a light and a model share an id (node names must be unique, or the
// importer renames one). INTERNAL when a file cannot be written.
absl::StatusOr<GltfWriteResult> WriteGltf(const BakeInput& input, const std::string& gltf_path);

}  // namespace cloudgi

#endif  // CLOUDGI_EXAMPLES_CITY_WRITE_GLTF_H_
