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

absl::StatusOr<LightmapSpill::Entry> LightmapSpill::Append(const std::string& bytes,
                                                           std::string model_id) {
  RETURN_IF_ERROR(file_.Write(end_, bytes.data(), bytes.size()));
  Entry entry{end_, static_cast<int64_t>(bytes.size()), std::move(model_id)};
  end_ += entry.bytes;
  return entry;
}

absl::StatusOr<std::string> LightmapSpill::Read(const std::map<size_t, Entry>& entries,
                                                size_t index, const char* what) const {
  const auto it = entries.find(index);
  if (it == entries.end()) {
    return absl::InternalError(
        absl::StrCat("finished models: model ", index, "'s ", what, " was not kept"));
  }
  std::string bytes(static_cast<size_t>(it->second.bytes), '\0');
  RETURN_IF_ERROR(file_.Read(it->second.offset, bytes.data(), bytes.size()));
  return bytes;
}

absl::Status LightmapSpill::Put(size_t index, const Lightmap& lightmap) {
  ASSIGN_OR_RETURN(Entry entry, Append(EncodeLightmap(lightmap), lightmap.model_id));
  lightmaps_[index] = std::move(entry);
  return absl::OkStatus();
}

absl::StatusOr<Lightmap> LightmapSpill::Get(size_t index) const {
  ASSIGN_OR_RETURN(const std::string bytes, Read(lightmaps_, index, "lightmap"));
  return DecodeLightmap(bytes, lightmaps_.at(index).model_id);
}

absl::Status LightmapSpill::PutRecord(size_t index, std::string id, RecordedModel entry) {
  BakeRecord alone;
  alone.models.emplace(id, std::move(entry));
  ASSIGN_OR_RETURN(Entry stored, Append(EncodeBakeRecord(alone), std::move(id)));
  records_[index] = std::move(stored);
  return absl::OkStatus();
}

absl::StatusOr<RecordedModel> LightmapSpill::GetRecord(size_t index) const {
  ASSIGN_OR_RETURN(const std::string bytes, Read(records_, index, "record entry"));
  ASSIGN_OR_RETURN(BakeRecord alone, DecodeBakeRecord(bytes));
  auto it = alone.models.find(records_.at(index).model_id);
  if (alone.models.size() != 1 || it == alone.models.end()) {
    return absl::InternalError(absl::StrCat("finished models: model ", index,
                                            "'s record entry came back as another model's"));
  }
  return std::move(it->second);
}

}  // namespace cloudgi
