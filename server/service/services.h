// The whole CloudGI service stack over one store, shared by the daemon (server/main.cc) and
// the in-process EmbeddedServer: store, cores, job runner and the three gRPC services.
#ifndef CLOUDGI_SERVER_SERVICE_SERVICES_H_
#define CLOUDGI_SERVER_SERVICE_SERVICES_H_

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "server/service/bake_service.h"
#include "server/service/blob_service.h"
#include "server/service/embedded.h"
#include "server/service/job_runner.h"
#include "server/service/scene_service.h"
#include "server/store/store.h"

namespace cloudgi {

// The receive cap every CloudGI server keeps (design §3): blobs travel in <= 1 MiB chunks.
inline constexpr int kMaxReceiveMessageBytes = 4 << 20;

// The worker binary: `configured` if set, else $CLOUDGI_WORKER, else cloudgi-worker next to
// the running executable, else the build tree's <exe dir>/../server/worker/cloudgi-worker.
// NOT_FOUND listing the places looked at.
absl::StatusOr<std::string> ResolveWorkerPath(const std::string& configured);

// Turns on the gRPC health service and reflection for every server built afterwards.
void EnableHealthAndReflection();

class CloudgiServices {
 public:
  static absl::StatusOr<std::unique_ptr<CloudgiServices>> Create(const ServerOptions& options);
  ~CloudgiServices();

  // Adds the services and the receive cap to `builder`; `this` must outlive the server.
  void RegisterWith(grpc::ServerBuilder& builder);
  // Cancels running bakes and waits for their threads; call before grpc::Server::Shutdown so
  // open bake streams can end.
  void Shutdown();

 private:
  CloudgiServices() = default;
  std::unique_ptr<Store> store_;
  std::unique_ptr<SceneCore> scene_core_;
  std::unique_ptr<JobRunner> runner_;
  std::unique_ptr<BakeCore> bake_core_;
  std::unique_ptr<BlobServiceImpl> blob_service_;
  std::unique_ptr<SceneServiceImpl> scene_service_;
  std::unique_ptr<BakeServiceImpl> bake_service_;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_SERVICE_SERVICES_H_
