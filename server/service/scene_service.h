// SceneService (design §3): per-entity patches against the head revision, and manifests.
// SceneCore holds the logic and knows nothing of gRPC; SceneServiceImpl maps its statuses.
#ifndef CLOUDGI_SERVER_SERVICE_SCENE_SERVICE_H_
#define CLOUDGI_SERVER_SERVICE_SCENE_SERVICE_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "cloudgi/v1/scene.grpc.pb.h"
#include "server/store/store.h"

namespace cloudgi {

inline constexpr int kMaxEntitiesPerPatch = 200000;
inline constexpr int64_t kMaxEntityBytes = 1 << 20;

class SceneCore {
 public:
  explicit SceneCore(Store* store) : store_(store) {}

  // Validates every upsert and removal, requires every referenced blob (FAILED_PRECONDITION
  // listing them, with the ApplyPatchResponse attached under kDetailsPayloadUrl), then moves the
  // head atomically. ABORTED when the base revision is not the head.
  absl::StatusOr<v1::ApplyPatchResponse> ApplyPatch(const v1::ScenePatch& patch);
  absl::StatusOr<v1::GetSceneResponse> GetScene(const v1::GetSceneRequest& req);
  // Every entity of an acknowledged revision, in manifest (key) order.
  absl::StatusOr<std::vector<v1::Entity>> LoadEntities(const std::string& scene_id,
                                                       const std::string& revision);

 private:
  absl::Status CheckBlobs(const v1::ScenePatch& patch, v1::ApplyPatchResponse* resp);
  absl::Status ApplyRemovals(const v1::ScenePatch& patch, Manifest* manifest, int* changed);

  Store* store_;
};

class SceneServiceImpl final : public v1::SceneService::Service {
 public:
  explicit SceneServiceImpl(SceneCore* core) : core_(core) {}
  grpc::Status ApplyPatch(grpc::ServerContext* ctx, const v1::ScenePatch* req,
                          v1::ApplyPatchResponse* resp) override;
  grpc::Status GetScene(grpc::ServerContext* ctx, const v1::GetSceneRequest* req,
                        v1::GetSceneResponse* resp) override;

 private:
  SceneCore* core_;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_SERVICE_SCENE_SERVICE_H_
