// CPU analysis of a model's TEXCOORD_1 layout: world/UV areas for LightmapSizeFor and overlap
// detection (design §4: overlapping islands would bake garbage, so a bake refuses them).
#ifndef CLOUDGI_SERVER_BAKE_UV_ANALYSIS_H_
#define CLOUDGI_SERVER_BAKE_UV_ANALYSIS_H_

#include <cstdint>
#include <glm/glm.hpp>
#include <vector>

#include "absl/status/status.h"
#include "common/mesh_blob.h"
#include "common/scene.h"
#include "server/bake/bake.h"

namespace cloudgi {

// Sum of the world-space triangle areas of `mesh` under `world` (m^2).
double WorldArea(const MeshData& mesh, const glm::mat4& world);
// Sum of the TEXCOORD_1 triangle areas (fraction of the unit square; overlaps count twice).
double UvArea(const MeshData& mesh);

// Lightmap texels per metre on the surface of `model` at lightmap side `size`:
// size / sqrt(world area / UV utilisation), the inverse of LightmapSizeFor's density rule.
// `fallback` (texels/m) when the area or the utilisation is zero.
double LightmapDensity(const Model& model, const MeshData& mesh, int size,
                       double fallback = BakeSettings::kDefaultTexelDensity);

struct UvOverlap {
  int64_t texels = 0;           // texel centres covered by more than one triangle
  uint32_t first_triangle = 0;  // an example pair (triangle indices into mesh.indices / 3)
  uint32_t second_triangle = 0;
};

// Rasterises the TEXCOORD_1 triangles at texel centres of a size x size lightmap with a
// top-left style fill rule, so triangles sharing an edge never both cover a centre on it.
UvOverlap FindUvOverlap(const MeshData& mesh, int size);

// The warnings for model `model` (whose mesh is `mesh`): TEXCOORD_1 coordinates outside
// [0, 1] (those parts are simply not baked). Empty for a clean layout. Overlaps are not a
// warning but a refusal: see RefuseOverlappingUvs.
std::vector<BakeWarning> CheckLightmapUvs(const Model& model, const MeshData& mesh);

// "model '<id>' mesh '<name>': N texels covered by overlapping TEXCOORD_1 triangles (e.g.
// triangles a and b)"; empty when `overlap` has no texels.
std::string OverlapMessage(const Model& model, const UvOverlap& overlap);

// Checks every model of `input` at its LightmapSizeFor size (CPU only, before any GPU work).
// INVALID_ARGUMENT listing every overlapping model (id, mesh name, texel count, example
// triangle pair), in scene order; OK when no model overlaps. `input` must be validated.
absl::Status RefuseOverlappingUvs(const BakeInput& input);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_UV_ANALYSIS_H_
