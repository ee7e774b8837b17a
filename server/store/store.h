// The server's store: a CAS for blobs (incl. entities and manifests) plus SQLite metadata.
//
// Scene revisions: a manifest is one line per entity, "<kind>/<id> <entity digest hash>\n",
// sorted by key; it is stored as a blob, and the revision id is its SHA-256 hash.
#ifndef CLOUDGI_SERVER_STORE_STORE_H_
#define CLOUDGI_SERVER_STORE_STORE_H_

#include <map>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "server/store/cas.h"
#include "server/store/meta_db.h"

namespace cloudgi {

// Entity key ("model/Floor") -> entity digest hash.
using Manifest = std::map<std::string, std::string>;

std::string EncodeManifest(const Manifest& manifest);
// Parses what EncodeManifest wrote; DATA_LOSS on anything else (manifests come from our CAS).
absl::StatusOr<Manifest> DecodeManifest(absl::string_view bytes);

inline constexpr int64_t kMaxManifestBytes = 64ll << 20;

class Store {
 public:
  // Opens or creates <dir>/cas, <dir>/tmp, <dir>/jobs and <dir>/meta.db.
  static absl::StatusOr<std::unique_ptr<Store>> Open(const std::string& dir);

  Cas& cas() { return *cas_; }
  MetaDb& db() { return *db_; }
  const std::string& dir() const { return dir_; }

  // The manifest of a revision the store acknowledged; NOT_FOUND naming scene and revision.
  absl::StatusOr<Manifest> LoadManifest(const std::string& scene_id, const std::string& revision);

 private:
  Store(std::string dir, std::unique_ptr<Cas> cas, std::unique_ptr<MetaDb> db)
      : dir_(std::move(dir)), cas_(std::move(cas)), db_(std::move(db)) {}
  std::string dir_;
  std::unique_ptr<Cas> cas_;
  std::unique_ptr<MetaDb> db_;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_STORE_STORE_H_
