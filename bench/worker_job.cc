#include "bench/worker_job.h"

#include <utility>

#include "cloudgi/v1/worker.pb.h"
#include "common/mesh_blob.h"
#include "common/status_macros.h"
#include "server/service/convert.h"
#include "server/worker/worker.h"

namespace cloudgi::bench {

absl::StatusOr<TempDir> WriteWorkerJob(const BakeInput& input) {
  ASSIGN_OR_RETURN(TempDir dir, TempDir::Make("bench_tiles"));
  ASSIGN_OR_RETURN(const std::unique_ptr<Cas> cas, Cas::Open(dir.Sub("store")));
  for (const auto& [hash, mesh] : input.meshes) {
    ASSIGN_OR_RETURN(const Digest d, cas->Put(EncodeMesh(mesh)));
    if (d.hash != hash) return absl::InternalError("a city mesh's digest is not its key");
  }
  if (!input.textures.empty()) return absl::InternalError("the city has textures");
  v1::WorkerJob job;
  for (v1::Entity& e : SceneToEntities(input.scene)) *job.add_entities() = std::move(e);
  *job.mutable_settings() = ToProto(input.settings);
  RETURN_IF_ERROR(WriteFileAtomic(dir.Sub("job"), job.SerializeAsString()));
  return dir;
}

absl::StatusOr<BakeInput> LoadWorkerJob(const std::string& job_file, const std::string& store_dir,
                                        std::unique_ptr<Cas>* cas,
                                        std::unique_ptr<MeshSource>* source) {
  ASSIGN_OR_RETURN(*cas, Cas::Open(store_dir));
  ASSIGN_OR_RETURN(const std::string bytes, ReadFile(job_file, int64_t{1} << 30));
  v1::WorkerJob job;
  if (!job.ParseFromString(bytes)) return absl::InvalidArgumentError("corrupt job file");
  ASSIGN_OR_RETURN(BakeInput input, LoadBakeInput(**cas, job, nullptr, source, 0));
  if (*source == nullptr) return absl::InternalError("the job's meshes were loaded, not streamed");
  return input;
}

}  // namespace cloudgi::bench
