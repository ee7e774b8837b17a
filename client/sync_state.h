// What a client remembers about its last successful sync (kept in <out>/.cloudgi/state.json),
// the per-entity diff that turns a scene into the smallest patch against it, and the tags
// `cloudgi bake --tag` records for `cloudgi minpatch` (<out>/.cloudgi/tags.json).
#ifndef CLOUDGI_CLIENT_SYNC_STATE_H_
#define CLOUDGI_CLIENT_SYNC_STATE_H_

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace cloudgi {

// One entity as synced: its wire kind (v1::EntityRef::Kind as an int), id and digest.
struct SyncedEntity {
  int kind = 0;
  std::string id;
  std::string digest;
  bool operator==(const SyncedEntity&) const = default;
};

// Entities keyed by EntityKey ("model/<id>", ...).
using EntityDigests = std::map<std::string, SyncedEntity>;

struct SyncState {
  std::string scene_id;
  std::string server;    // identity of the server/store the revision lives on
  std::string revision;  // empty = nothing synced yet
  EntityDigests entities;
};

// Reads <out>/.cloudgi/state.json. A missing file is an empty state; a corrupt one is reported
// as an error naming the file (the caller may then start from an empty state).
absl::StatusOr<SyncState> LoadSyncState(const std::string& out_dir);
// Writes the state atomically (temp file + rename), creating <out>/.cloudgi.
absl::Status SaveSyncState(const std::string& out_dir, const SyncState& state);

struct EntityDiff {
  std::vector<std::string> upserts;   // keys of entities that are new or whose digest changed
  std::vector<std::string> removals;  // keys of `base` entities gone from `current`
  bool empty() const { return upserts.empty() && removals.empty(); }
};

// Sorted by key; unchanged entities appear in neither list.
EntityDiff DiffEntities(const EntityDigests& current, const EntityDigests& base);

// A scene revision as the server names it: 64 lowercase hex digits (SHA-256).
bool IsRevisionDigest(const std::string& s);

// Tag name -> revision, as recorded in <out>/.cloudgi/tags.json ({"v1": "<revision>", ...}).
using Tags = std::map<std::string, std::string>;

// <out>/.cloudgi/tags.json.
std::string TagsPath(const std::string& out_dir);
// A tag is [A-Za-z0-9._-]+, neither "HEAD" nor 64 hex digits (those name revisions); else
// INVALID_ARGUMENT naming the tag.
absl::Status ValidateTagName(const std::string& name);
// A missing file is no tags; a malformed one is an error naming the file (and the bad tag).
absl::StatusOr<Tags> LoadTags(const std::string& out_dir);
// Records (or moves) `name` -> `revision` and rewrites the file atomically.
absl::Status SaveTag(const std::string& out_dir, const std::string& name,
                     const std::string& revision);

}  // namespace cloudgi

#endif  // CLOUDGI_CLIENT_SYNC_STATE_H_
