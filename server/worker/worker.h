// cloudgi-worker's logic (design §5): one bake job in a child process. Reads a WorkerJob file,
// turns its entities into a Scene, loads meshes and textures from the store's CAS, calls Bake(),
// writes every lightmap's canonical bytes into the CAS and a WorkerResult file. Progress goes
// to `progress_out` in the line protocol of server/worker/protocol.h.
#ifndef CLOUDGI_SERVER_WORKER_WORKER_H_
#define CLOUDGI_SERVER_WORKER_WORKER_H_

#include <cstdio>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "cloudgi/v1/worker.pb.h"
#include "server/bake/bake.h"
#include "server/store/cas.h"

namespace cloudgi {

struct WorkerArgs {
  std::string store_dir;
  std::string job_file;
  std::string result_file;
};

// Parses `--store DIR --job FILE --result FILE`; INVALID_ARGUMENT on anything else.
absl::StatusOr<WorkerArgs> ParseWorkerArgs(int argc, char** argv);

// Loads every mesh and texture the scene references (errors name the model/material).
absl::StatusOr<BakeInput> LoadBakeInput(const Cas& cas, const v1::WorkerJob& job);

// Runs the whole job; the result file exists only when this returns OK.
absl::Status RunWorker(const WorkerArgs& args, std::FILE* progress_out);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_WORKER_WORKER_H_
