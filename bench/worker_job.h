// bench_tiles --meshes store: a case handed to its child as the daemon hands a worker its job.
// The parent writes the input's meshes into a content store in a temporary folder and its scene
// and settings into a worker job file there; the child loads the job as cloudgi-worker does
// (LoadBakeInput) with every mesh left in the store, so it never holds the city's meshes, nor
// the holes they would leave in its heap.
#ifndef CLOUDGI_BENCH_WORKER_JOB_H_
#define CLOUDGI_BENCH_WORKER_JOB_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "bench/temp_dir.h"
#include "server/bake/bake.h"
#include "server/bake/mesh_source.h"
#include "server/store/cas.h"

namespace cloudgi::bench {

// The folder holds "store" (the CAS) and "job" (the WorkerJob). INTERNAL for an input with
// textures or a mesh whose digest is not its key (the city has neither).
absl::StatusOr<TempDir> WriteWorkerJob(const BakeInput& input);

// The job's input, its meshes read through `*source` from the store `*cas` (both set here).
absl::StatusOr<BakeInput> LoadWorkerJob(const std::string& job_file, const std::string& store_dir,
                                        std::unique_ptr<Cas>* cas,
                                        std::unique_ptr<MeshSource>* source);

}  // namespace cloudgi::bench

#endif  // CLOUDGI_BENCH_WORKER_JOB_H_
