#include "server/service/services.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <unistd.h>

#include <filesystem>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {

bool IsExecutable(const std::string& path) {
  std::error_code ec;
  return std::filesystem::is_regular_file(path, ec) && ::access(path.c_str(), X_OK) == 0;
}

}  // namespace

absl::StatusOr<std::string> ResolveWorkerPath(const std::string& configured) {
  std::vector<std::string> candidates;
  if (!configured.empty()) {
    candidates.push_back(configured);
  } else if (const char* env = std::getenv("CLOUDGI_WORKER"); env && *env) {
    candidates.push_back(env);
  } else {
    std::error_code ec;
    const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
    if (!ec) {
      candidates.push_back((exe.parent_path() / "cloudgi-worker").string());
      candidates.push_back(
          (exe.parent_path().parent_path() / "server" / "worker" / "cloudgi-worker").string());
    }
  }
  for (const std::string& c : candidates) {
    if (IsExecutable(c)) return std::filesystem::absolute(c).string();
  }
  return absl::NotFoundError(absl::StrCat("bake worker binary cloudgi-worker not found (looked at ",
                                          absl::StrJoin(candidates, ", "),
                                          "); set CLOUDGI_WORKER or --worker"));
}

void EnableHealthAndReflection() {
  static const bool once = [] {
    grpc::EnableDefaultHealthCheckService(true);
    grpc::reflection::InitProtoReflectionServerBuilderPlugin();
    return true;
  }();
  (void)once;
}

absl::StatusOr<std::unique_ptr<CloudgiServices>> CloudgiServices::Create(
    const ServerOptions& options) {
  if (options.store_dir.empty()) return absl::InvalidArgumentError("no store directory given");
  std::unique_ptr<CloudgiServices> s(new CloudgiServices());
  ASSIGN_OR_RETURN(s->store_, Store::Open(options.store_dir));
  JobRunnerOptions ro;
  ASSIGN_OR_RETURN(ro.worker_path, ResolveWorkerPath(options.worker_path));
  ro.max_concurrent = std::max(1, options.max_concurrent_bakes);
  ro.address_space_bytes = options.worker_address_space_bytes;
  ro.wall_seconds = options.worker_wall_seconds;
  ro.derived_cache_bytes = options.derived_cache_bytes;
  ro.stream_meshes_above_bytes = options.stream_meshes_above_bytes;
  ro.serving_workers = options.serving_workers;
  // Leave one core to the RPC threads (design §5).
  ro.lp_num_threads = std::max(1, static_cast<int>(std::thread::hardware_concurrency()) - 1);
  s->scene_core_ = std::make_unique<SceneCore>(s->store_.get());
  s->runner_ = std::make_unique<JobRunner>(s->store_.get(), ro);
  s->bake_core_ =
      std::make_unique<BakeCore>(s->store_.get(), s->scene_core_.get(), s->runner_.get());
  s->blob_service_ = std::make_unique<BlobServiceImpl>(s->store_.get());
  s->scene_service_ = std::make_unique<SceneServiceImpl>(s->scene_core_.get());
  s->bake_service_ = std::make_unique<BakeServiceImpl>(s->bake_core_.get());
  return s;
}

CloudgiServices::~CloudgiServices() { Shutdown(); }

void CloudgiServices::RegisterWith(grpc::ServerBuilder& builder) {
  builder.SetMaxReceiveMessageSize(kMaxReceiveMessageBytes);
  builder.RegisterService(blob_service_.get());
  builder.RegisterService(scene_service_.get());
  builder.RegisterService(bake_service_.get());
}

void CloudgiServices::Shutdown() {
  if (runner_) runner_->Shutdown();
}

}  // namespace cloudgi
