#include "server/store/meta_db.h"

#include <sqlite3.h>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {

constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS scenes(
  id TEXT PRIMARY KEY,
  head TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS revisions(
  scene_id TEXT NOT NULL,
  revision TEXT NOT NULL,
  parent TEXT NOT NULL,
  manifest_hash TEXT NOT NULL,
  manifest_size INTEGER NOT NULL,
  created REAL NOT NULL,
  PRIMARY KEY(scene_id, revision));
CREATE TABLE IF NOT EXISTS jobs(
  id TEXT PRIMARY KEY,
  scene_id TEXT NOT NULL,
  revision TEXT NOT NULL,
  action_key TEXT NOT NULL,
  state INTEGER NOT NULL,
  error TEXT NOT NULL,
  error_code INTEGER NOT NULL,
  result_hash TEXT NOT NULL,
  result_size INTEGER NOT NULL,
  created REAL NOT NULL,
  finished REAL NOT NULL);
CREATE TABLE IF NOT EXISTS action_cache(
  action_key TEXT PRIMARY KEY,
  result_hash TEXT NOT NULL,
  result_size INTEGER NOT NULL);
)sql";

// Resets a statement on scope exit so it can be reused.
class StmtGuard {
 public:
  explicit StmtGuard(sqlite3_stmt* s) : s_(s) {}
  ~StmtGuard() {
    sqlite3_reset(s_);
    sqlite3_clear_bindings(s_);
  }

 private:
  sqlite3_stmt* s_;
};

void BindText(sqlite3_stmt* s, int i, const std::string& v) {
  sqlite3_bind_text(s, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
}

std::string ColumnText(sqlite3_stmt* s, int i) {
  const unsigned char* p = sqlite3_column_text(s, i);
  return p ? std::string(reinterpret_cast<const char*>(p),
                         static_cast<size_t>(sqlite3_column_bytes(s, i)))
           : std::string();
}

}  // namespace

absl::StatusOr<std::unique_ptr<MetaDb>> MetaDb::Open(const std::string& path) {
  sqlite3* db = nullptr;
  const int rc = sqlite3_open_v2(
      path.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  if (rc != SQLITE_OK) {
    std::string msg = db ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
    sqlite3_close(db);
    return absl::InternalError(absl::StrCat("open metadata db '", path, "': ", msg));
  }
  std::unique_ptr<MetaDb> meta(new MetaDb(db));
  RETURN_IF_ERROR(meta->Init());
  return meta;
}

MetaDb::~MetaDb() {
  for (sqlite3_stmt* s : {head_, insert_rev_, upsert_scene_, get_rev_, put_job_, get_job_,
                          get_action_, put_action_}) {
    sqlite3_finalize(s);
  }
  sqlite3_close(db_);
}

absl::Status MetaDb::Error(const char* what) const {
  return absl::InternalError(absl::StrCat("metadata db: ", what, ": ", sqlite3_errmsg(db_)));
}

absl::Status MetaDb::Exec(const char* sql) {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    std::string msg = err ? err : "unknown error";
    sqlite3_free(err);
    return absl::InternalError(absl::StrCat("metadata db: ", msg));
  }
  return absl::OkStatus();
}

absl::Status MetaDb::Prepare(const char* sql, sqlite3_stmt** stmt) {
  if (sqlite3_prepare_v2(db_, sql, -1, stmt, nullptr) != SQLITE_OK) return Error(sql);
  return absl::OkStatus();
}

absl::Status MetaDb::Init() {
  sqlite3_busy_timeout(db_, 5000);
  RETURN_IF_ERROR(Exec("PRAGMA journal_mode=WAL;"));
  RETURN_IF_ERROR(Exec("PRAGMA synchronous=FULL;"));
  RETURN_IF_ERROR(Exec(kSchema));
  RETURN_IF_ERROR(Prepare("SELECT head FROM scenes WHERE id=?1", &head_));
  RETURN_IF_ERROR(Prepare(
      "INSERT OR IGNORE INTO revisions(scene_id, revision, parent, manifest_hash, manifest_size,"
      " created) VALUES(?1, ?2, ?3, ?4, ?5, ?6)",
      &insert_rev_));
  RETURN_IF_ERROR(
      Prepare("INSERT OR REPLACE INTO scenes(id, head) VALUES(?1, ?2)", &upsert_scene_));
  RETURN_IF_ERROR(
      Prepare("SELECT parent, manifest_hash, manifest_size, created FROM revisions"
              " WHERE scene_id=?1 AND revision=?2",
              &get_rev_));
  RETURN_IF_ERROR(Prepare(
      "INSERT OR REPLACE INTO jobs(id, scene_id, revision, action_key, state, error, error_code,"
      " result_hash, result_size, created, finished)"
      " VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)",
      &put_job_));
  RETURN_IF_ERROR(Prepare(
      "SELECT scene_id, revision, action_key, state, error, error_code, result_hash, result_size,"
      " created, finished FROM jobs WHERE id=?1",
      &get_job_));
  RETURN_IF_ERROR(Prepare("SELECT result_hash, result_size FROM action_cache WHERE action_key=?1",
                          &get_action_));
  RETURN_IF_ERROR(
      Prepare("INSERT OR REPLACE INTO action_cache(action_key, result_hash, result_size)"
              " VALUES(?1, ?2, ?3)",
              &put_action_));
  return absl::OkStatus();
}

absl::StatusOr<std::optional<std::string>> MetaDb::Head(const std::string& scene_id) {
  std::lock_guard<std::mutex> lock(mu_);
  StmtGuard g(head_);
  BindText(head_, 1, scene_id);
  const int rc = sqlite3_step(head_);
  if (rc == SQLITE_DONE) return std::optional<std::string>();
  if (rc != SQLITE_ROW) return Error("read scene head");
  return std::optional<std::string>(ColumnText(head_, 0));
}

absl::Status MetaDb::CommitRevision(const RevisionRecord& rec) {
  std::lock_guard<std::mutex> lock(mu_);
  // IMMEDIATE takes the write lock up front, so the head check and the move are one step even
  // against another process sharing the database.
  RETURN_IF_ERROR(Exec("BEGIN IMMEDIATE"));
  absl::Status st = [&]() -> absl::Status {
    {
      StmtGuard g(head_);
      BindText(head_, 1, rec.scene_id);
      const int rc = sqlite3_step(head_);
      if (rc != SQLITE_DONE && rc != SQLITE_ROW) return Error("read scene head");
      const std::string head = rc == SQLITE_ROW ? ColumnText(head_, 0) : std::string();
      if (head != rec.parent) {
        return absl::AbortedError(absl::StrCat("scene '", rec.scene_id, "': base revision ",
                                               rec.parent.empty() ? "(none)" : rec.parent,
                                               " is not the head ",
                                               head.empty() ? "(none)" : head));
      }
    }
    {
      StmtGuard g(insert_rev_);
      BindText(insert_rev_, 1, rec.scene_id);
      BindText(insert_rev_, 2, rec.revision);
      BindText(insert_rev_, 3, rec.parent);
      BindText(insert_rev_, 4, rec.manifest.hash);
      sqlite3_bind_int64(insert_rev_, 5, rec.manifest.size);
      sqlite3_bind_double(insert_rev_, 6, rec.created_unix);
      if (sqlite3_step(insert_rev_) != SQLITE_DONE) return Error("insert revision");
    }
    StmtGuard g(upsert_scene_);
    BindText(upsert_scene_, 1, rec.scene_id);
    BindText(upsert_scene_, 2, rec.revision);
    if (sqlite3_step(upsert_scene_) != SQLITE_DONE) return Error("move scene head");
    return absl::OkStatus();
  }();
  if (!st.ok()) {
    Exec("ROLLBACK").IgnoreError();
    return st;
  }
  return Exec("COMMIT");
}

absl::StatusOr<std::optional<RevisionRecord>> MetaDb::GetRevision(const std::string& scene_id,
                                                                  const std::string& revision) {
  std::lock_guard<std::mutex> lock(mu_);
  StmtGuard g(get_rev_);
  BindText(get_rev_, 1, scene_id);
  BindText(get_rev_, 2, revision);
  const int rc = sqlite3_step(get_rev_);
  if (rc == SQLITE_DONE) return std::optional<RevisionRecord>();
  if (rc != SQLITE_ROW) return Error("read revision");
  RevisionRecord rec;
  rec.scene_id = scene_id;
  rec.revision = revision;
  rec.parent = ColumnText(get_rev_, 0);
  rec.manifest = Digest{ColumnText(get_rev_, 1), sqlite3_column_int64(get_rev_, 2)};
  rec.created_unix = sqlite3_column_double(get_rev_, 3);
  return std::optional<RevisionRecord>(std::move(rec));
}

absl::Status MetaDb::PutJob(const JobRecord& job) {
  std::lock_guard<std::mutex> lock(mu_);
  StmtGuard g(put_job_);
  BindText(put_job_, 1, job.id);
  BindText(put_job_, 2, job.scene_id);
  BindText(put_job_, 3, job.revision);
  BindText(put_job_, 4, job.action_key);
  sqlite3_bind_int(put_job_, 5, static_cast<int>(job.state));
  BindText(put_job_, 6, job.error);
  sqlite3_bind_int(put_job_, 7, job.error_code);
  BindText(put_job_, 8, job.result.hash);
  sqlite3_bind_int64(put_job_, 9, job.result.size);
  sqlite3_bind_double(put_job_, 10, job.created_unix);
  sqlite3_bind_double(put_job_, 11, job.finished_unix);
  if (sqlite3_step(put_job_) != SQLITE_DONE) return Error("write job");
  return absl::OkStatus();
}

absl::StatusOr<std::optional<JobRecord>> MetaDb::GetJob(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  StmtGuard g(get_job_);
  BindText(get_job_, 1, id);
  const int rc = sqlite3_step(get_job_);
  if (rc == SQLITE_DONE) return std::optional<JobRecord>();
  if (rc != SQLITE_ROW) return Error("read job");
  JobRecord j;
  j.id = id;
  j.scene_id = ColumnText(get_job_, 0);
  j.revision = ColumnText(get_job_, 1);
  j.action_key = ColumnText(get_job_, 2);
  j.state = static_cast<JobState>(sqlite3_column_int(get_job_, 3));
  j.error = ColumnText(get_job_, 4);
  j.error_code = sqlite3_column_int(get_job_, 5);
  j.result = Digest{ColumnText(get_job_, 6), sqlite3_column_int64(get_job_, 7)};
  j.created_unix = sqlite3_column_double(get_job_, 8);
  j.finished_unix = sqlite3_column_double(get_job_, 9);
  return std::optional<JobRecord>(std::move(j));
}

absl::StatusOr<std::optional<Digest>> MetaDb::LookupAction(const std::string& action_key) {
  std::lock_guard<std::mutex> lock(mu_);
  StmtGuard g(get_action_);
  BindText(get_action_, 1, action_key);
  const int rc = sqlite3_step(get_action_);
  if (rc == SQLITE_DONE) return std::optional<Digest>();
  if (rc != SQLITE_ROW) return Error("read action cache");
  return std::optional<Digest>(
      Digest{ColumnText(get_action_, 0), sqlite3_column_int64(get_action_, 1)});
}

absl::Status MetaDb::PutAction(const std::string& action_key, const Digest& result) {
  std::lock_guard<std::mutex> lock(mu_);
  StmtGuard g(put_action_);
  BindText(put_action_, 1, action_key);
  BindText(put_action_, 2, result.hash);
  sqlite3_bind_int64(put_action_, 3, result.size);
  if (sqlite3_step(put_action_) != SQLITE_DONE) return Error("write action cache");
  return absl::OkStatus();
}

}  // namespace cloudgi
