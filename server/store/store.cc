#include "server/store/store.h"

#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"

namespace cloudgi {

std::string EncodeManifest(const Manifest& manifest) {
  std::string out;
  for (const auto& [key, hash] : manifest) absl::StrAppend(&out, key, " ", hash, "\n");
  return out;
}

absl::StatusOr<Manifest> DecodeManifest(absl::string_view bytes) {
  Manifest m;
  int line_no = 0;
  while (!bytes.empty()) {
    ++line_no;
    const size_t nl = bytes.find('\n');
    if (nl == absl::string_view::npos) {
      return absl::DataLossError(absl::StrCat("manifest line ", line_no, " is unterminated"));
    }
    const absl::string_view line = bytes.substr(0, nl);
    bytes.remove_prefix(nl + 1);
    // Ids may contain spaces; the hash is the fixed-width last field.
    const size_t sp = line.rfind(' ');
    if (sp == absl::string_view::npos || !IsValidHash(line.substr(sp + 1))) {
      return absl::DataLossError(absl::StrCat("manifest line ", line_no, " is malformed"));
    }
    std::string key(line.substr(0, sp));
    if (!m.empty() && !(m.rbegin()->first < key)) {
      return absl::DataLossError(absl::StrCat("manifest line ", line_no, " is out of order"));
    }
    m.emplace_hint(m.end(), std::move(key), std::string(line.substr(sp + 1)));
  }
  return m;
}

absl::StatusOr<std::unique_ptr<Store>> Store::Open(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir + "/jobs", ec);
  if (ec) return absl::InternalError(absl::StrCat("create store '", dir, "': ", ec.message()));
  ASSIGN_OR_RETURN(std::unique_ptr<Cas> cas, Cas::Open(dir));
  ASSIGN_OR_RETURN(std::unique_ptr<MetaDb> db, MetaDb::Open(dir + "/meta.db"));
  return std::unique_ptr<Store>(new Store(dir, std::move(cas), std::move(db)));
}

absl::StatusOr<Manifest> Store::LoadManifest(const std::string& scene_id,
                                             const std::string& revision) {
  ASSIGN_OR_RETURN(std::optional<RevisionRecord> rec, db_->GetRevision(scene_id, revision));
  if (!rec) {
    return absl::NotFoundError(
        absl::StrCat("scene '", scene_id, "' has no revision '", revision, "'"));
  }
  ASSIGN_OR_RETURN(std::string bytes, cas_->ReadAll(rec->manifest.hash, kMaxManifestBytes));
  return DecodeManifest(bytes);
}

}  // namespace cloudgi
