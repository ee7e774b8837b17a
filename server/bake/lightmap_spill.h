// The finished lightmaps of a tiled bake, held in a temporary file from their tile to the end
// of the bake (the seams, then the output). The lightmaps baked so far grow with the world (11 MiB
// at 1 km² and 0.5 texels/m by the last tile); in the file they are not resident while the later
// tiles bake, and the peak memory stays the tiles' own.
#ifndef CLOUDGI_SERVER_BAKE_LIGHTMAP_SPILL_H_
#define CLOUDGI_SERVER_BAKE_LIGHTMAP_SPILL_H_

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>

#include "absl/status/statusor.h"
#include "common/lightmap.h"
#include "server/bake/temp_file.h"

namespace cloudgi {

class LightmapSpill {
 public:
  static absl::StatusOr<LightmapSpill> Create();

  // Writes model `index`'s lightmap (EncodeLightmap's bytes) at the end of the file.
  absl::Status Put(size_t index, const Lightmap& lightmap);
  bool Has(size_t index) const { return where_.count(index) > 0; }
  // Reads it back, bit for bit what Put wrote; it stays in the file.
  absl::StatusOr<Lightmap> Get(size_t index) const;

 private:
  struct Entry {
    int64_t offset = 0, bytes = 0;
    std::string model_id;
  };
  TempFile file_;
  int64_t end_ = 0;
  std::map<size_t, Entry> where_;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_LIGHTMAP_SPILL_H_
