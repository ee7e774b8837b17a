#include "server/bake/lightmap_spill.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"

namespace cloudgi {

absl::StatusOr<LightmapSpill> LightmapSpill::Create(size_t models) {
  LightmapSpill s;
  ASSIGN_OR_RETURN(s.file_, TempFile::Create("finished lightmaps"));
  s.lightmaps_.resize(models);
  s.records_.resize(models);
  return s;
}

absl::Status LightmapSpill::Append(size_t index, const std::string& model_id,
                                   const std::string& payload, std::vector<Entry>& entries,
                                   const char* what) {
  if (index >= entries.size()) {
    return absl::InternalError(absl::StrCat("finished models: model ", index, "'s ", what,
                                            " is past the ", entries.size(), " models planned"));
  }
  const std::string bytes = model_id + payload;
  RETURN_IF_ERROR(file_.Write(end_, bytes.data(), bytes.size()));
  entries[index] = {end_, static_cast<int64_t>(bytes.size()),
                    static_cast<int64_t>(model_id.size())};
  end_ += static_cast<int64_t>(bytes.size());
  return absl::OkStatus();
}

absl::StatusOr<LightmapSpill::Stored> LightmapSpill::Read(const std::vector<Entry>& entries,
                                                          size_t index, const char* what) const {
  if (index >= entries.size() || entries[index].bytes == 0) {
    return absl::InternalError(
        absl::StrCat("finished models: model ", index, "'s ", what, " was not kept"));
  }
  const Entry& e = entries[index];
  std::string bytes(static_cast<size_t>(e.bytes), '\0');
  RETURN_IF_ERROR(file_.Read(e.offset, bytes.data(), bytes.size()));
  Stored out;
  out.model_id = bytes.substr(0, static_cast<size_t>(e.id_bytes));
  out.payload = bytes.substr(static_cast<size_t>(e.id_bytes));
  return out;
}

absl::Status LightmapSpill::Put(size_t index, const Lightmap& lightmap) {
  return Append(index, lightmap.model_id, EncodeLightmap(lightmap), lightmaps_, "lightmap");
}

absl::StatusOr<Lightmap> LightmapSpill::Get(size_t index) const {
  ASSIGN_OR_RETURN(const Stored stored, Read(lightmaps_, index, "lightmap"));
  return DecodeLightmap(stored.payload, stored.model_id);
}

absl::Status LightmapSpill::PutRecord(size_t index, std::string id, RecordedModel entry) {
  BakeRecord alone;
  alone.models.emplace(id, std::move(entry));
  return Append(index, id, EncodeBakeRecord(alone), records_, "record entry");
}

absl::StatusOr<RecordedModel> LightmapSpill::GetRecord(size_t index) const {
  ASSIGN_OR_RETURN(const Stored stored, Read(records_, index, "record entry"));
  ASSIGN_OR_RETURN(BakeRecord alone, DecodeBakeRecord(stored.payload));
  auto it = alone.models.find(stored.model_id);
  if (alone.models.size() != 1 || it == alone.models.end()) {
    return absl::InternalError(absl::StrCat("finished models: model ", index,
                                            "'s record entry came back as another model's"));
  }
  return std::move(it->second);
}

}  // namespace cloudgi
