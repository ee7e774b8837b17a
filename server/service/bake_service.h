// BakeService (design §3): StartBake / WatchBake stream a job's events; CancelBake kills it.
// BakeCore holds the logic (no gRPC types beyond the messages); BakeServiceImpl is the edge.
#ifndef CLOUDGI_SERVER_SERVICE_BAKE_SERVICE_H_
#define CLOUDGI_SERVER_SERVICE_BAKE_SERVICE_H_

#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>

#include "absl/status/statusor.h"
#include "cloudgi/v1/bake.grpc.pb.h"
#include "common/scene.h"
#include "server/service/job.h"
#include "server/service/job_runner.h"
#include "server/service/scene_service.h"
#include "server/store/store.h"

namespace cloudgi {

// Where a stream's events go. `write` returns false once the client is gone.
struct BakeEventSink {
  std::function<bool(const v1::BakeEvent&)> write;
  std::function<bool()> client_gone;
};

// Action key: SHA-256 over the revision, the deterministic bytes of the normalised settings
// and the baker version, so any of the three changing misses the cache. settings.exact is part
// of them: a revision has an exact key (exact = true) and an incremental one (exact = false,
// docs/minpatch.md). A result that reused no lightmap is stored under both.
std::string ActionKey(const std::string& revision, const BakeSettings& settings);

// How far back through a revision's parents a bake looks for an earlier bake to start from.
inline constexpr int kMaxBaseDepth = 64;

// What a client holds: model id -> lightmap digest hash. `stated`: the client itself gave these
// digests (its `known`, or a known_revision whose fingerprint it matched), so an unchanged
// lightmap's notice can leave its digest out; false when the digests came from naming a revision
// alone (the client's copy may differ and must see the server's digest).
struct KnownLightmaps {
  std::map<std::string, std::string> digests;
  std::set<std::string> unstated;  // ids whose digest came from known_revision unproven
};

class BakeCore {
 public:
  BakeCore(Store* store, SceneCore* scenes, JobRunner* runner)
      : store_(store), scenes_(scenes), runner_(runner) {}

  // Validates the request (NOT_FOUND unknown scene/revision, INVALID_ARGUMENT bad settings or
  // entities) and returns a job: already finished when the action is cached, else running.
  absl::StatusOr<std::shared_ptr<Job>> Start(const v1::BakeRequest& req);
  // A job of this server's lifetime, or one recorded before a restart; NOT_FOUND otherwise.
  absl::StatusOr<std::shared_ptr<Job>> Find(const std::string& job_id);
  // True when the job was running and is now being cancelled.
  absl::StatusOr<bool> Cancel(const std::string& job_id);

  // The request's `known` with the lightmaps of `known_revision`'s bake added (NOT_FOUND when
  // that revision has no finished bake with the request's settings).
  absl::StatusOr<KnownLightmaps> Known(const v1::BakeRequest& req);

  // Sends the latest progress, then (once finished OK) per model LightmapReady and its bytes
  // as LightmapChunks unless `known` already holds its digest, then Done. Returns the job's
  // final status (CANCELLED after CancelBake), or CANCELLED when the client goes away: the job
  // itself keeps running either way.
  absl::Status Stream(const Job& job, const KnownLightmaps& known, const BakeEventSink& sink);

 private:
  std::optional<v1::WorkerResult> CachedResult(const std::string& action_key);
  // The request's settings with the server's defaults filled in (the memory budget).
  absl::StatusOr<BakeSettings> Resolve(const v1::BakeSettings& wire);
  // The finished bake of `revision` with `settings`: its incremental result, else its exact one
  // (only the exact one with settings.exact).
  std::optional<v1::WorkerResult> ResultOf(const std::string& revision, BakeSettings settings);
  // The nearest ancestor of `revision` (its parent first, at most kMaxBaseDepth back) with a
  // finished bake that left a bake record, for an incremental bake.
  std::optional<v1::WorkerBase> FindBase(const std::string& scene_id, const std::string& revision,
                                         const BakeSettings& settings);
  absl::StatusOr<std::shared_ptr<Job>> JobFromRecord(const JobRecord& rec);
  void Register(const std::shared_ptr<Job>& job, JobState state);

  Store* store_;
  SceneCore* scenes_;
  JobRunner* runner_;
  std::mutex mu_;
  std::map<std::string, std::shared_ptr<Job>> jobs_;
};

class BakeServiceImpl final : public v1::BakeService::Service {
 public:
  explicit BakeServiceImpl(BakeCore* core) : core_(core) {}
  grpc::Status StartBake(grpc::ServerContext* ctx, const v1::BakeRequest* req,
                         grpc::ServerWriter<v1::BakeEvent>* writer) override;
  grpc::Status WatchBake(grpc::ServerContext* ctx, const v1::WatchBakeRequest* req,
                         grpc::ServerWriter<v1::BakeEvent>* writer) override;
  grpc::Status CancelBake(grpc::ServerContext* ctx, const v1::CancelBakeRequest* req,
                          v1::CancelBakeResponse* resp) override;

 private:
  BakeCore* core_;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_SERVICE_BAKE_SERVICE_H_
