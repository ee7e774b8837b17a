// The finished models of a tiled bake, held in a temporary file from their tile to the end of
// the bake: their lightmaps (for the seams, then the output) and their bake record entries (for
// the output). Both grow with the world (at 1 km² and 0.5 texels/m by the last tile: 11 MiB of
// lightmaps, ~10 MiB of record surfels); in the file they are not resident while the later tiles
// bake, and the tiles' peak memory stays their own.
#ifndef CLOUDGI_SERVER_BAKE_LIGHTMAP_SPILL_H_
#define CLOUDGI_SERVER_BAKE_LIGHTMAP_SPILL_H_

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/lightmap.h"
#include "server/bake/bake_record.h"
#include "server/bake/temp_file.h"

namespace cloudgi {

class LightmapSpill {
 public:
  // For the models of scene-order index 0 .. models − 1. Its index is sized here, once: grown
  // model by model through the tiles, its entries pinned heap pages between the tiles' own
  // (the 1 km² city: two maps of 2,498 nodes with their model ids, ~0.5 MiB).
  static absl::StatusOr<LightmapSpill> Create(size_t models);

  // Writes model `index`'s lightmap (its id, then EncodeLightmap's bytes) at the end of the file.
  absl::Status Put(size_t index, const Lightmap& lightmap);
  bool Has(size_t index) const { return index < lightmaps_.size() && lightmaps_[index].bytes > 0; }
  // Reads it back, bit for bit what Put wrote; it stays in the file.
  absl::StatusOr<Lightmap> Get(size_t index) const;

  // The same for model `index`'s record entry (EncodeBakeRecord's bytes of it alone).
  absl::Status PutRecord(size_t index, std::string id, RecordedModel entry);
  bool HasRecord(size_t index) const {
    return index < records_.size() && records_[index].bytes > 0;
  }
  absl::StatusOr<RecordedModel> GetRecord(size_t index) const;

 private:
  struct Entry {
    int64_t offset = 0;  // the model id's first byte in the file; the payload follows it
    int64_t bytes = 0;   // id and payload; 0 = not kept
    int64_t id_bytes = 0;
  };
  struct Stored {
    std::string model_id, payload;
  };
  absl::Status Append(size_t index, const std::string& model_id, const std::string& payload,
                      std::vector<Entry>& entries, const char* what);
  absl::StatusOr<Stored> Read(const std::vector<Entry>& entries, size_t index,
                              const char* what) const;

  TempFile file_;
  int64_t end_ = 0;
  std::vector<Entry> lightmaps_, records_;  // by scene-order model index
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_LIGHTMAP_SPILL_H_
