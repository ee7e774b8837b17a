// A procedural game-level scene for the direct-light benchmark: ground tiles, buildings, crates,
// walls and poles, point lights with a range, and a sun. Plain structs straight into a BakeInput
// (no glTF). Deterministic: a fixed seed and a platform-independent PRNG, so the same options
// give byte-identical meshes on every machine.
//
// World space: metres, +Y up (glTF convention), the level centred on the origin in XZ.
#ifndef CLOUDGI_BENCH_CITY_SCENE_H_
#define CLOUDGI_BENCH_CITY_SCENE_H_

#include <cstdint>

#include "absl/status/statusor.h"
#include "server/bake/bake.h"

namespace cloudgi {

struct CityOptions {
  int point_lights = 1;     // plus one directional sun, always
  int tiles_per_side = 3;   // ground: tiles_per_side^2 square tiles
  float tile_size = 12.0f;  // metres
  int buildings = 8;        // 3.5-7 m footprint, 3-8 m tall
  int crates = 20;          // 1-2.5 m cubes-ish
  int walls = 7;            // 5-10 m long, 0.3 m thick
  int poles = 6;            // 0.2 m square, 4-6 m tall
  float texel_density = BakeSettings::kDefaultTexelDensity;  // texels/m, BakeSettings too
  int supersample = BakeSettings::kDefaultSupersample;
  uint64_t seed = 0x5eed'c17e'0000'0001ull;

  int models() const {
    return tiles_per_side * tiles_per_side + buildings + crates + walls + poles;
  }
  // The benchmark's scene: 50 models, ~1 M lightmap texels at the default density.
  static CityOptions Default() { return {}; }
  // A 12-model scene at 4 texels/m, for smoke tests.
  static CityOptions Quick();
};

// Builds the scene. Geometry does not depend on point_lights: the light count only adds lights,
// so cases with different light counts bake the same surfaces. Chart padding in the lightmap
// UVs is sized for `texel_density` (2 texels between charts).
absl::StatusOr<BakeInput> MakeCityScene(const CityOptions& options);

// Total lightmap texels (sum of size^2 over models) the baker will allocate for `input`.
int64_t CityTexels(const BakeInput& input);

}  // namespace cloudgi

#endif  // CLOUDGI_BENCH_CITY_SCENE_H_
