// One bake job's shared state: written by the job's runner thread, read by any number of
// StartBake/WatchBake streams (a client disconnect leaves the job running; WatchBake replays
// the latest progress, every lightmap and Done).
#ifndef CLOUDGI_SERVER_SERVICE_JOB_H_
#define CLOUDGI_SERVER_SERVICE_JOB_H_

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "cloudgi/v1/bake.pb.h"
#include "cloudgi/v1/worker.pb.h"

namespace cloudgi {

class Job {
 public:
  struct View {
    uint64_t version = 0;  // bumps on every change
    v1::Progress progress;
    bool finished = false;
    absl::Status status;                     // when finished
    std::optional<v1::WorkerResult> result;  // when finished OK
    bool cached = false;
    double wall_seconds = 0;
  };

  // `action_key` is where the result goes in the action cache; an exact result (one that
  // reused nothing) also goes under `exact_key` when that differs (bake_service.h).
  Job(std::string id, std::string scene_id, std::string revision, std::string action_key,
      std::string exact_key = "");

  const std::string& id() const { return id_; }
  const std::string& scene_id() const { return scene_id_; }
  const std::string& revision() const { return revision_; }
  const std::string& action_key() const { return action_key_; }
  const std::string& exact_key() const { return exact_key_; }

  void SetProgress(const v1::Progress& p);
  // Final; later calls are ignored.
  void Finish(absl::Status status, std::optional<v1::WorkerResult> result, bool cached);

  // Returns the state once its version differs from `seen` or `timeout` passes.
  View WaitNewer(uint64_t seen, std::chrono::milliseconds timeout) const;
  View Snapshot() const { return WaitNewer(~0ull, std::chrono::milliseconds(0)); }

  // Returns false when the job had already finished.
  bool RequestCancel();
  bool cancel_requested() const;
  double Elapsed() const;

 private:
  const std::string id_, scene_id_, revision_, action_key_, exact_key_;
  const std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  mutable std::mutex mu_;
  mutable std::condition_variable cv_;
  View state_;
  bool cancel_ = false;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_SERVICE_JOB_H_
