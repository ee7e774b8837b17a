// The finished models of a tiled bake, held in a temporary file from their tile to the end of
// the bake: their lightmaps (for the seams, then the output) and their bake record entries (for
// the output). Both grow with the world (at 1 km² and 0.5 texels/m by the last tile: 11 MiB of
// lightmaps, ~10 MiB of record surfels); in the file they are not resident while the later tiles
// bake, and the tiles' peak memory stays their own.
#ifndef CLOUDGI_SERVER_BAKE_LIGHTMAP_SPILL_H_
#define CLOUDGI_SERVER_BAKE_LIGHTMAP_SPILL_H_

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>

#include "absl/status/statusor.h"
#include "common/lightmap.h"
#include "server/bake/bake_record.h"
#include "server/bake/temp_file.h"

namespace cloudgi {

class LightmapSpill {
 public:
  static absl::StatusOr<LightmapSpill> Create();

  // Writes model `index`'s lightmap (EncodeLightmap's bytes) at the end of the file.
  absl::Status Put(size_t index, const Lightmap& lightmap);
  bool Has(size_t index) const { return lightmaps_.count(index) > 0; }
  // Reads it back, bit for bit what Put wrote; it stays in the file.
  absl::StatusOr<Lightmap> Get(size_t index) const;

  // The same for model `index`'s record entry (EncodeBakeRecord's bytes of it alone).
  absl::Status PutRecord(size_t index, std::string id, RecordedModel entry);
  bool HasRecord(size_t index) const { return records_.count(index) > 0; }
  absl::StatusOr<RecordedModel> GetRecord(size_t index) const;

 private:
  struct Entry {
    int64_t offset = 0, bytes = 0;
    std::string model_id;
  };
  absl::StatusOr<Entry> Append(const std::string& bytes, std::string model_id);
  absl::StatusOr<std::string> Read(const std::map<size_t, Entry>& entries, size_t index,
                                   const char* what) const;

  TempFile file_;
  int64_t end_ = 0;
  std::map<size_t, Entry> lightmaps_, records_;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_LIGHTMAP_SPILL_H_
