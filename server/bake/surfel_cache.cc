#include "server/bake/surfel_cache.h"

#include <cstring>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {

// Bytes of a model's record in the file: its surfels, E_direct, then one byte per coarse flag.
int64_t RecordBytes(size_t count) {
  return static_cast<int64_t>(count * (sizeof(Surfel) + sizeof(glm::vec3) + 1));
}

}  // namespace

absl::StatusOr<const ModelSurfels*> SurfelCache::Find(size_t m) {
  if (auto it = models_.find(m); it != models_.end()) return &it->second;
  auto it = spilled_.find(m);
  if (it == spilled_.end()) return nullptr;
  const Spilled at = it->second;
  std::string bytes(static_cast<size_t>(RecordBytes(at.count)), '\0');
  RETURN_IF_ERROR(file_.Read(at.offset, bytes.data(), bytes.size()));
  ModelSurfels s;
  s.surfels.resize(at.count);
  s.direct.resize(at.count);
  const char* p = bytes.data();
  std::memcpy(s.surfels.data(), p, at.count * sizeof(Surfel));
  p += at.count * sizeof(Surfel);
  std::memcpy(s.direct.data(), p, at.count * sizeof(glm::vec3));
  p += at.count * sizeof(glm::vec3);
  s.coarse.resize(at.count);
  for (size_t i = 0; i < at.count; ++i) s.coarse[i] = p[i] != 0;
  spilled_.erase(it);  // its bytes stay in the file, unread: the file only grows
  return &(models_[m] = std::move(s));
}

const ModelSurfels& SurfelCache::Put(size_t m, ModelSurfels surfels) {
  return models_[m] = std::move(surfels);
}

absl::Status SurfelCache::Settle(const std::vector<size_t>& release,
                                 const std::vector<size_t>& spill) {
  for (const size_t m : release) models_.erase(m), spilled_.erase(m);
  for (const size_t m : spill) {
    auto it = models_.find(m);
    if (it == models_.end()) continue;
    const ModelSurfels& s = it->second;
    const size_t n = s.surfels.size();
    if (s.direct.size() != n || s.coarse.size() != n) {
      return absl::InternalError(absl::StrCat("surfel cache: model ", m, " has ", n, " surfels, ",
                                              s.direct.size(), " E_direct and ", s.coarse.size(),
                                              " coarse flags"));
    }
    if (!file_.open()) {
      ASSIGN_OR_RETURN(file_, TempFile::Create("fine surfel cache"));
    }
    std::string bytes;
    bytes.reserve(static_cast<size_t>(RecordBytes(n)));
    bytes.append(reinterpret_cast<const char*>(s.surfels.data()), n * sizeof(Surfel));
    bytes.append(reinterpret_cast<const char*>(s.direct.data()), n * sizeof(glm::vec3));
    for (size_t i = 0; i < n; ++i) bytes.push_back(s.coarse[i] ? 1 : 0);
    RETURN_IF_ERROR(file_.Write(end_, bytes.data(), bytes.size()));
    spilled_[m] = {end_, n};
    end_ += static_cast<int64_t>(bytes.size());
    models_.erase(it);
  }
  return absl::OkStatus();
}

}  // namespace cloudgi
