// cloudgi-worker: runs one bake job for the daemon (see server/worker/protocol.h for the
// stdout/stderr protocol and server/worker/worker.h for what it does).
#include <cstdio>

#include "server/worker/protocol.h"
#include "server/worker/worker.h"

int main(int argc, char** argv) {
  absl::StatusOr<cloudgi::WorkerArgs> args = cloudgi::ParseWorkerArgs(argc, argv);
  absl::Status st = args.status();
  if (st.ok()) st = cloudgi::RunWorker(*std::move(args), stdout);
  if (st.ok()) return 0;
  std::fputs(cloudgi::FormatErrorLine(st).c_str(), stderr);
  return st.code() == absl::StatusCode::kInvalidArgument ? 2 : 1;
}
