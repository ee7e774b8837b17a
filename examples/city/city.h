// A procedural city for large-world bakes (issue 5): a street grid of ~80-120 m blocks with
// buildings or parks, street lamps with point lights, a sun and a sky. Plain structs straight
// into a BakeInput; examples/city/write_gltf.h writes it as glTF. Deterministic: the same options
// give byte-identical meshes on every machine (a platform-independent PRNG, no std::
// distributions, no trigonometry).
//
// World space: metres, +Y up (glTF convention), the city centred on the origin in XZ, the
// ground at y = 0. Model ids (sorted-friendly, zero-padded):
//   block_II_JJ/ground       block ground: pavement ring + paving or grass inside
//   block_II_JJ/building_NN  buildings (II = block column along +X, JJ = block row along +Z)
//   block_II_JJ/tree_NN, block_II_JJ/planter_NN   park furniture
//   street/x_JJ_II           street along X on street line JJ (of constant z), beside column II
//   street/z_II_JJ           street along Z on street line II (of constant x), beside row JJ
//   street/crossing_II_JJ    the square where street lines II (x) and JJ (z) cross
//   lamp/NNNN                lamp pole; its light is lamp/NNNN/light
// and the sun is the light "sun".
#ifndef CLOUDGI_EXAMPLES_CITY_CITY_H_
#define CLOUDGI_EXAMPLES_CITY_CITY_H_

#include <cstdint>

#include "absl/status/statusor.h"
#include "server/bake/bake.h"

namespace cloudgi {

struct CityWorldOptions {
  // The world is side_m x side_m metres in XZ: 245 m ~ 0.06 km^2, 500 m = 0.25 km^2,
  // 1000 m = 1 km^2. Counts grow about linearly with the area.
  float side_m = 500.0f;
  // Lightmap texels per metre: written to BakeInput.settings.texel_density and used for the
  // 2-texel gap between lightmap charts.
  float texel_density = BakeSettings::kDefaultTexelDensity;
  uint64_t seed = 0xc17e'5eed'0000'0001ull;

  static constexpr float kMinSide = 60.0f;    // room for one block between two streets
  static constexpr float kMaxSide = 4000.0f;  // 16 km^2: ~50 k models
};

// Builds the city. INVALID_ARGUMENT for a side outside [kMinSide, kMaxSide] or a texel density
// that is not positive. Every mesh passes ValidateMesh; TEXCOORD_1 charts do not overlap at the
// lightmap size LightmapSizeFor gives at `texel_density`.
absl::StatusOr<BakeInput> MakeCity(const CityWorldOptions& options);

}  // namespace cloudgi

#endif  // CLOUDGI_EXAMPLES_CITY_CITY_H_
