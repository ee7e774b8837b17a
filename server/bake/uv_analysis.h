// CPU analysis of a model's TEXCOORD_1 layout: world/UV areas for LightmapSizeFor and overlap
// detection (design §4: overlapping islands would bake garbage, so they are reported).
#ifndef CLOUDGI_SERVER_BAKE_UV_ANALYSIS_H_
#define CLOUDGI_SERVER_BAKE_UV_ANALYSIS_H_

#include <cstdint>
#include <glm/glm.hpp>
#include <vector>

#include "common/mesh_blob.h"
#include "common/scene.h"
#include "server/bake/bake.h"

namespace cloudgi {

// Sum of the world-space triangle areas of `mesh` under `world` (m^2).
double WorldArea(const MeshData& mesh, const glm::mat4& world);
// Sum of the TEXCOORD_1 triangle areas (fraction of the unit square; overlaps count twice).
double UvArea(const MeshData& mesh);

struct UvOverlap {
  int64_t texels = 0;           // texel centres covered by more than one triangle
  uint32_t first_triangle = 0;  // an example pair (triangle indices into mesh.indices / 3)
  uint32_t second_triangle = 0;
};

// Rasterises the TEXCOORD_1 triangles at texel centres of a size x size lightmap with a
// top-left style fill rule, so triangles sharing an edge never both cover a centre on it.
UvOverlap FindUvOverlap(const MeshData& mesh, int size);

// The warnings for model `model` (whose mesh is `mesh`) at lightmap side `size`: overlapping
// TEXCOORD_1 triangles and TEXCOORD_1 coordinates outside [0, 1]. Empty for a clean layout.
std::vector<BakeWarning> CheckLightmapUvs(const Model& model, const MeshData& mesh, int size);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_UV_ANALYSIS_H_
