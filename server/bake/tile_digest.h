// Digests of a tile's inputs (issue 5): tiles are independent jobs, named by what they read, so
// a farm can spread them over machines and a later bake can tell which tiles an edit touched.
#ifndef CLOUDGI_SERVER_BAKE_TILE_DIGEST_H_
#define CLOUDGI_SERVER_BAKE_TILE_DIGEST_H_

#include <string>
#include <vector>

#include "server/bake/bake.h"
#include "server/bake/lights.h"
#include "server/bake/tiles.h"

namespace cloudgi {

// SHA-256 (hex) of what the world beyond every tile's margin contributes: the coarse cloud (its
// surfels and per-bounce radiosity, bit for bit) and, when a sun casts shadows, every caster of
// the sun cache. `coarse_bytes` is the cloud's raw bytes (empty for an untiled bake).
std::string FarFieldDigest(const BakeInput& input, const std::string& coarse_bytes);

// The tile's digests (hex):
//   near:   the settings that shape texels, the tile's cell and margin, its nearby models (mesh
//           digests, transforms, flags, materials with their texture digests), every light that
//           reaches them and, for point and spot lights, every caster within the light's range.
//   inputs: near + the far-field digest: everything the tile's lightmaps depend on. Equal
//           inputs digests give bit-identical lightmaps of the tile's models.
struct TileDigests {
  std::string near;
  std::string inputs;
};
TileDigests DigestTile(const BakeInput& input, const std::vector<Bounds>& model_bounds,
                       const Tile& tile, float tile_size, float tile_margin,
                       int64_t sun_cache_bytes, const std::string& far_digest);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_TILE_DIGEST_H_
