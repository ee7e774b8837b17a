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

struct SyncResult {
  std::string revision;
  int upserts = 0;  // entities sent
  int removals = 0;
  int blobs_uploaded = 0;
  int64_t bytes_uploaded = 0;
  bool rebased = false;  // the saved state did not match the server: diffed against its head
};

struct BakeResult {
  Manifest manifest;
  std::map<std::string, Lightmap> lightmaps;  // every model's lightmap, by model id
  int files_written = 0;                      // EXRs (re)written
  int files_kept = 0;                         // EXRs left untouched (same digest)
  v1::BakeStats stats;                        // as the server reports them
};

using ProgressFn = std::function<void(const ProgressUpdate&)>;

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
  absl::StatusOr<BakeResult> Bake(const std::string& scene_id, const std::string& revision,
                                  const BakeSettings& settings, const ImportedScene& scene,
                                  const std::string& out_dir, const ProgressFn& progress);

 private:
  struct Base {
    std::string revision;
    EntityDigests entities;
  };
  absl::StatusOr<Base> FetchHead(const std::string& scene_id);
  // Uploads every blob of `scene` the server lacks; returns (count, bytes).
  absl::StatusOr<std::pair<int, int64_t>> UploadMissing(const ImportedScene& scene,
                                                        const std::vector<Digest>& blobs);
  absl::Status WriteBlob(const Digest& digest, const std::string& bytes);

  std::string identity_;
  std::unique_ptr<v1::BlobService::Stub> blobs_;
  std::unique_ptr<v1::SceneService::Stub> scenes_;
  std::unique_ptr<v1::BakeService::Stub> bakes_;
};

}  // namespace cloudgi

#endif  // CLOUDGI_CLIENT_CLIENT_H_
