// An in-process CloudGI server: the same services as the daemon over a local store, reached
// through an in-process gRPC channel. Bakes still run in a cloudgi-worker child (design §1).
#ifndef CLOUDGI_SERVER_SERVICE_EMBEDDED_H_
#define CLOUDGI_SERVER_SERVICE_EMBEDDED_H_

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "absl/status/statusor.h"

namespace cloudgi {

struct ServerOptions {
  std::string store_dir;    // created if missing
  std::string worker_path;  // cloudgi-worker binary; empty = next to the running executable
  int max_concurrent_bakes = 1;
  int64_t worker_address_space_bytes = 16ll << 30;  // RLIMIT_AS for a bake child
  int worker_wall_seconds = 3600;                   // kill a bake child after this
  // What bakes keep of their shadow maps for later bakes (<store>/derived, derived_cache.h).
  int64_t derived_cache_bytes = int64_t{2} << 30;
  // A bake whose mesh blobs are more than this reads them from the store as it needs them, in a
  // cache its plan sizes (server/bake/mesh_source.h), instead of loading them all first.
  int64_t stream_meshes_above_bytes = int64_t{256} << 20;
  // Bakes run in serving worker children that keep a warm Vulkan device from job to job, one
  // waiting ahead of the next job (job_runner.h); false: a fresh child per job.
  bool serving_workers = true;
};

class EmbeddedServer {
 public:
  static absl::StatusOr<std::unique_ptr<EmbeddedServer>> Start(const ServerOptions& options);
  virtual ~EmbeddedServer() = default;
  virtual std::shared_ptr<grpc::Channel> Channel() = 0;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_SERVICE_EMBEDDED_H_
