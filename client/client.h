// The CloudGI client (design §1, §3): syncs an imported scene to a server as per-entity patches
// and runs bakes, writing lightmaps into an output folder. Works over any grpc::Channel, so the
// embedded server (server/service/embedded.h) and a remote daemon share this code.
#ifndef CLOUDGI_CLIENT_CLIENT_H_
#define CLOUDGI_CLIENT_CLIENT_H_

#include <grpcpp/grpcpp.h>

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>

#include "absl/status/statusor.h"
#include "client/output_files.h"
#include "client/progress.h"
#include "client/sync_state.h"
#include "cloudgi/v1/bake.grpc.pb.h"
#include "cloudgi/v1/blob.grpc.pb.h"
#include "cloudgi/v1/scene.grpc.pb.h"
#include "common/gltf_import.h"
#include "common/lightmap.h"
#include "common/scene.h"

namespace cloudgi {

// grpc::Status -> absl::Status (the code numbers are the same), prefixed with `what`.
absl::Status FromGrpc(const grpc::Status& s, absl::string_view what);

// Wire byte counts below are protobuf sizes (ByteSizeLong: what the messages serialize to),
// without gRPC's 5-byte message framing or HTTP/2 headers, so they measure the protocol's
// payload the same way over any channel (the embedded server's in-process one included).
using MessageBytes = std::map<std::string, int64_t>;  // by message type or event kind

struct SyncResult {
  std::string revision;
  int upserts = 0;  // entities sent
  int removals = 0;
  int blobs_uploaded = 0;
  int64_t bytes_uploaded = 0;
  bool rebased = false;  // the saved state did not match the server: diffed against its head
  // Every request message the sync sent (GetScene, FindMissingBlobs, WriteBlob chunks with
  // their data, ScenePatch, retries included) and every response it received, in bytes.
  int64_t request_bytes = 0;
  int64_t response_bytes = 0;
  MessageBytes request_bytes_by_message;  // by message type, e.g. "ScenePatch"
};

struct BakeResult {
  Manifest manifest;
  std::map<std::string, Lightmap> lightmaps;  // every model's lightmap, by model id
  int files_written = 0;                      // EXRs (re)written
  int files_kept = 0;                         // EXRs left untouched (same digest)
  v1::BakeStats stats;                        // as the server reports them
  std::string job_id;
  int reattaches = 0;  // WatchBake re-attaches after the stream broke
  // Bytes of the BakeRequest and any WatchBakeRequest sent, and of every BakeEvent received
  // over all streams (see MessageBytes); events by kind: "progress", "lightmap", "chunk",
  // "warning", "done".
  int64_t request_bytes = 0;
  int64_t event_bytes = 0;
  MessageBytes event_bytes_by_kind;
};

using ProgressFn = std::function<void(const ProgressUpdate&)>;

// One bake's lightmaps as its event stream delivers them: each LightmapReady and its chunks,
// verified against the announced digest, kept across re-attaches (Client::StreamBake).
class LightmapCollector {
 public:
  struct Received {
    v1::LightmapReady ready;
    std::optional<Lightmap> lightmap;  // empty when `ready.unchanged()`: the known copy holds
  };

  // `models`: the ids the bake must return. `known`: model id -> digest hash of the lightmap
  // the caller holds, which the server then does not send. `known_revision`: the request names
  // one, so the caller also holds what the server reports as `known_digest`.
  LightmapCollector(std::set<std::string> models, std::map<std::string, std::string> known,
                    bool known_revision = false);

  // What the client holds now, to send as `known`: the caller's lightmaps overlaid by those
  // received so far.
  std::map<std::string, std::string> Known() const;
  absl::Status OnEvent(const v1::BakeEvent& ev, const ProgressFn& progress);
  // The stream broke: a lightmap whose chunks were cut is dropped, to be received again.
  void Interrupted() { pending_.reset(); }
  // Every model arrived, the last chunk included, and the stream ended with Done.
  absl::Status CheckComplete() const;

  std::map<std::string, Received> TakeReceived() { return std::move(received_); }
  const v1::Done& done() const { return *done_; }
  const std::set<std::pair<std::string, std::string>>& warnings() const { return warnings_; }
  int64_t bytes_received() const { return bytes_received_; }  // chunk bytes, all streams

  // Wire bytes of the bake's requests and events, all streams (see MessageBytes).
  void CountRequest(const google::protobuf::Message& request);
  void CountEvent(const v1::BakeEvent& ev);
  void CountResponse(const google::protobuf::Message& response);  // other replies (ReadBlob)
  int64_t request_bytes() const { return request_bytes_; }
  int64_t event_bytes() const { return event_bytes_; }
  const MessageBytes& event_bytes_by_kind() const { return event_bytes_by_kind_; }

 private:
  absl::Status OnReady(const v1::LightmapReady& ready);
  absl::Status OnChunk(const v1::LightmapChunk& chunk);

  std::set<std::string> models_;
  std::map<std::string, std::string> known_;
  bool known_revision_;
  std::map<std::string, Received> received_;
  std::optional<v1::LightmapReady> pending_;  // the lightmap whose chunks are arriving
  std::string bytes_;
  std::optional<v1::Done> done_;
  std::set<std::pair<std::string, std::string>> warnings_;  // (entity, message)
  int64_t bytes_received_ = 0;
  int64_t request_bytes_ = 0;
  int64_t event_bytes_ = 0;
  MessageBytes event_bytes_by_kind_;
};

// A scene revision as the server holds it.
struct SceneRevision {
  std::string revision;
  EntityDigests entities;  // by EntityKey ("model/<id>", ...)
  std::set<std::string> ModelIds() const;
};

class Client {
 public:
  // `server_identity` names the server/store (e.g. "grpc://127.0.0.1:50051" or
  // "embedded:/abs/store"); the saved sync state is only trusted for the same identity.
  Client(std::shared_ptr<grpc::Channel> channel, std::string server_identity);

  // Makes the server's scene `scene_id` equal `scene`, sending only what changed since the
  // state saved in <out_dir>/.cloudgi/state.json, and saves the new state.
  absl::StatusOr<SyncResult> Sync(const std::string& scene_id, const ImportedScene& scene,
                                  const std::string& out_dir);

  // Bakes `revision` and writes <out_dir>/lightmaps/*.exr and <out_dir>/lightmaps.json.
  // Lightmaps the output folder already holds are `known`, and their files are kept.
  absl::StatusOr<BakeResult> Bake(const std::string& scene_id, const std::string& revision,
                                  const BakeSettings& settings, const ImportedScene& scene,
                                  const std::string& out_dir, const ProgressFn& progress);

  // Runs `request` (its `known` is replaced by `collector.Known()`) into `collector`. When the
  // stream breaks with UNAVAILABLE or INTERNAL after the first event named the job, re-attaches
  // with WatchBake(job, known = what the collector holds now) a few times with a short backoff:
  // a job is never started twice. A watch that gets only progress and then the same status
  // has replayed the job's own end, which is returned. Sets `job_id`; returns the number of
  // re-attaches.
  // ReadBlob of an unchanged lightmap the output folder lacks (BakeRequest.known_revision
  // vouched for it), checked against its digest; bytes counted in `collector`.
  absl::StatusOr<Lightmap> ReadLightmap(const v1::LightmapReady& ready,
                                        LightmapCollector& collector);

  absl::StatusOr<int> StreamBake(const v1::BakeRequest& request, LightmapCollector& collector,
                                 const ProgressFn& progress, std::string& job_id);

  // GetScene: the scene's revision `revision` (empty = its head). NOT_FOUND names both.
  absl::StatusOr<SceneRevision> GetScene(const std::string& scene_id, const std::string& revision);

 private:
  using Base = SceneRevision;
  // GetScene, counting its messages' bytes into `counted` when given.
  absl::StatusOr<SceneRevision> FetchScene(const std::string& scene_id, const std::string& revision,
                                           SyncResult* counted);
  // The head, or an empty Base for a scene the server does not have yet.
  absl::StatusOr<Base> FetchHead(const std::string& scene_id, SyncResult& counted);
  // Uploads every blob of `scene` the server lacks; returns (count, bytes).
  absl::StatusOr<std::pair<int, int64_t>> UploadMissing(const ImportedScene& scene,
                                                        const std::vector<Digest>& blobs,
                                                        SyncResult& counted);
  absl::Status WriteBlob(const Digest& digest, const std::string& bytes, SyncResult& counted);

  std::string identity_;
  std::unique_ptr<v1::BlobService::Stub> blobs_;
  std::unique_ptr<v1::SceneService::Stub> scenes_;
  std::unique_ptr<v1::BakeService::Stub> bakes_;
};

}  // namespace cloudgi

#endif  // CLOUDGI_CLIENT_CLIENT_H_
