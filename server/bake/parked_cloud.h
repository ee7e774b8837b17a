// A coarse cloud held in a temporary file from its solve to the end of the tiles (issue 5). The
// tiles read it only to merge their far fields (far_field.h), one tile at a time; held in the
// heap it was 1.6 MiB of resident memory at 1 km² through every tile, growing with the world
// (an incremental bake's far field, the earlier record's surfels, is ten times that). Mapped,
// its pages are the page cache's and count in the bake's resident memory only during a merge.
#ifndef CLOUDGI_SERVER_BAKE_PARKED_CLOUD_H_
#define CLOUDGI_SERVER_BAKE_PARKED_CLOUD_H_

#include <cstddef>
#include <string>

#include "absl/status/statusor.h"
#include "server/bake/indirect.h"
#include "server/bake/temp_file.h"

namespace cloudgi {

class ParkedCloud {
 public:
  // Writes the cloud's RawBytes() to a new temporary file, and hands them to `raw_bytes` if set
  // (the far field's digest reads them). INTERNAL if its arrays differ in length.
  static absl::StatusOr<ParkedCloud> Park(const CoarseCloud& cloud,
                                          std::string* raw_bytes = nullptr);

  // The cloud bit for bit, valid while this lives (the view's spans point into `file`).
  struct Mapped {
    FileView file;
    CoarseView view;
  };
  absl::StatusOr<Mapped> Map() const;

  size_t surfels() const { return surfels_; }
  size_t bounces() const { return bounces_; }

 private:
  TempFile file_;
  size_t surfels_ = 0;
  size_t bounces_ = 0;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_PARKED_CLOUD_H_
