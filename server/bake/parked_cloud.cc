#include "server/bake/parked_cloud.h"

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "common/status_macros.h"

namespace cloudgi {
namespace {

// The file holds RawBytes: surfels, model indices, then each bounce's radiosity. Each array
// starts at a multiple of its element's alignment (64, 4, 4 bytes after 64 · n).
size_t FileBytes(size_t surfels, size_t bounces) {
  return surfels * (sizeof(Surfel) + sizeof(int32_t) + bounces * sizeof(glm::vec3));
}

}  // namespace

absl::StatusOr<ParkedCloud> ParkedCloud::Park(const CoarseCloud& cloud, std::string* raw_bytes) {
  ParkedCloud parked;
  parked.surfels_ = cloud.surfels.size();
  parked.bounces_ = cloud.radiosity.size();
  if (cloud.models.size() != parked.surfels_) {
    return absl::InternalError("coarse cloud: its model indices do not match its surfels");
  }
  for (const std::vector<glm::vec3>& b : cloud.radiosity) {
    if (b.size() != parked.surfels_) {
      return absl::InternalError("coarse cloud: a bounce's radiosity does not match its surfels");
    }
  }
  ASSIGN_OR_RETURN(parked.file_, TempFile::Create("coarse cloud"));
  std::string raw = cloud.RawBytes();
  RETURN_IF_ERROR(parked.file_.Write(0, raw.data(), raw.size()));
  if (raw_bytes) *raw_bytes = std::move(raw);
  return parked;
}

absl::StatusOr<ParkedCloud::Mapped> ParkedCloud::Map() const {
  Mapped m;
  ASSIGN_OR_RETURN(m.file, file_.Map(FileBytes(surfels_, bounces_)));
  const char* at = m.file.data();
  m.view.surfels = {reinterpret_cast<const Surfel*>(at), surfels_};
  at += surfels_ * sizeof(Surfel);
  m.view.models = {reinterpret_cast<const int32_t*>(at), surfels_};
  at += surfels_ * sizeof(int32_t);
  for (size_t k = 0; k < bounces_; ++k) {
    m.view.radiosity.emplace_back(reinterpret_cast<const glm::vec3*>(at), surfels_);
    at += surfels_ * sizeof(glm::vec3);
  }
  return m;
}

}  // namespace cloudgi
