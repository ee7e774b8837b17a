#include "server/bake/lightmap_spill.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"

namespace cloudgi {

absl::StatusOr<LightmapSpill> LightmapSpill::Create() {
  LightmapSpill s;
  ASSIGN_OR_RETURN(s.file_, TempFile::Create("finished lightmaps"));
  return s;
}

absl::Status LightmapSpill::Put(size_t index, const Lightmap& lightmap) {
  const std::string bytes = EncodeLightmap(lightmap);
  RETURN_IF_ERROR(file_.Write(end_, bytes.data(), bytes.size()));
  where_[index] = {end_, static_cast<int64_t>(bytes.size()), lightmap.model_id};
  end_ += static_cast<int64_t>(bytes.size());
  return absl::OkStatus();
}

absl::StatusOr<Lightmap> LightmapSpill::Get(size_t index) const {
  const auto it = where_.find(index);
  if (it == where_.end()) {
    return absl::InternalError(absl::StrCat("finished lightmaps: model ", index, " was not kept"));
  }
  std::string bytes(static_cast<size_t>(it->second.bytes), '\0');
  RETURN_IF_ERROR(file_.Read(it->second.offset, bytes.data(), bytes.size()));
  return DecodeLightmap(bytes, it->second.model_id);
}

}  // namespace cloudgi
