// Store metadata in SQLite (<store>/meta.db; WAL, synchronous=FULL so an acknowledged commit
// survives power loss): scene heads, revisions, bake job records and the action cache.
// Thread-safe: one connection behind a mutex (metadata operations are tiny).
#ifndef CLOUDGI_SERVER_STORE_META_DB_H_
#define CLOUDGI_SERVER_STORE_META_DB_H_

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/digest.h"

struct sqlite3;
struct sqlite3_stmt;

namespace cloudgi {

struct RevisionRecord {
  std::string scene_id;
  std::string revision;  // hex SHA-256 of the manifest
  std::string parent;    // previous head ("" for a scene's first revision)
  Digest manifest;       // the manifest blob
  double created_unix = 0;
};

enum class JobState { kQueued = 0, kRunning = 1, kDone = 2, kFailed = 3, kCancelled = 4 };

struct JobRecord {
  std::string id;
  std::string scene_id;
  std::string revision;
  std::string action_key;
  JobState state = JobState::kQueued;
  std::string error;   // absl status text for kFailed/kCancelled
  int error_code = 0;  // absl::StatusCode
  Digest result;       // serialized WorkerResult blob (kDone)
  double created_unix = 0;
  double finished_unix = 0;
};

class MetaDb {
 public:
  static absl::StatusOr<std::unique_ptr<MetaDb>> Open(const std::string& path);
  ~MetaDb();
  MetaDb(const MetaDb&) = delete;
  MetaDb& operator=(const MetaDb&) = delete;

  // The scene's head revision; nullopt when the scene does not exist.
  absl::StatusOr<std::optional<std::string>> Head(const std::string& scene_id);
  // Records `rec` and moves the head to it in one transaction, provided the head is still
  // `rec.parent` (empty parent = the scene must not exist yet); ABORTED otherwise.
  absl::Status CommitRevision(const RevisionRecord& rec);
  absl::StatusOr<std::optional<RevisionRecord>> GetRevision(const std::string& scene_id,
                                                            const std::string& revision);

  absl::Status PutJob(const JobRecord& job);  // insert or replace
  absl::StatusOr<std::optional<JobRecord>> GetJob(const std::string& id);

  absl::StatusOr<std::optional<Digest>> LookupAction(const std::string& action_key);
  absl::Status PutAction(const std::string& action_key, const Digest& result);

 private:
  explicit MetaDb(sqlite3* db) : db_(db) {}
  absl::Status Init();
  absl::Status Exec(const char* sql);
  absl::Status Prepare(const char* sql, sqlite3_stmt** stmt);
  absl::Status Error(const char* what) const;

  std::mutex mu_;
  sqlite3* db_;
  sqlite3_stmt* head_ = nullptr;
  sqlite3_stmt* insert_rev_ = nullptr;
  sqlite3_stmt* upsert_scene_ = nullptr;
  sqlite3_stmt* get_rev_ = nullptr;
  sqlite3_stmt* put_job_ = nullptr;
  sqlite3_stmt* get_job_ = nullptr;
  sqlite3_stmt* get_action_ = nullptr;
  sqlite3_stmt* put_action_ = nullptr;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_STORE_META_DB_H_
