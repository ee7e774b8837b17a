// The fine surfels of a tiled bake's models between the tiles that need them (issue 5,
// docs/tiles.md "Memory").
#ifndef CLOUDGI_SERVER_BAKE_SURFEL_CACHE_H_
#define CLOUDGI_SERVER_BAKE_SURFEL_CACHE_H_

#include <cstddef>
#include <cstdint>
#include <glm/glm.hpp>
#include <map>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "server/bake/octree/surfel.h"
#include "server/bake/temp_file.h"

namespace cloudgi {

// One model's surfels before any bounce.
struct ModelSurfels {
  std::vector<Surfel> surfels;
  std::vector<glm::vec3> direct;  // E_direct per surfel, lux
  std::vector<bool> coarse;       // on the even rows and columns of its raster (SolveBounces)
};

// A tiled bake's fine surfels, made once per model (raster, direct light, read-back: most of a
// tile's time) and kept from the first tile whose margin the model meets to the last: a model is
// near several tiles, and its surfels do not depend on the tile. Tiles go row by row, so the
// models along the next row wait a whole row for it: in memory they would grow with the world's
// side (the 1 km² city: ~0.9 MiB more than the 0.06 km² city's at a tile's start). Models that
// the next tile does not need wait in a temporary file instead, and come back bit for bit.
class SurfelCache {
 public:
  // Model `m`'s surfels (scene-order index), read back from the file if they wait there; null
  // when they were never put here or have been released.
  absl::StatusOr<const ModelSurfels*> Find(size_t m);
  const ModelSurfels& Put(size_t m, ModelSurfels surfels);
  // After a tile has its surfels: `release` (models no later tile needs) leave; `spill` (models
  // a later tile needs, but not the next one) go to the file.
  absl::Status Settle(const std::vector<size_t>& release, const std::vector<size_t>& spill);

  size_t resident() const { return models_.size(); }
  size_t spilled() const { return spilled_.size(); }

 private:
  struct Spilled {
    int64_t offset = 0;
    size_t count = 0;  // surfels
  };
  std::map<size_t, ModelSurfels> models_;
  std::map<size_t, Spilled> spilled_;
  TempFile file_;  // opened at the first spill
  int64_t end_ = 0;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_SURFEL_CACHE_H_
