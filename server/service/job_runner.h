// Runs bake jobs in cloudgi-worker children (design §5), at most `max_concurrent` at a time,
// each on its own thread. A child that crashes is retried once; a child that reports a bake
// error (its status line) is not. Successful results go into the action cache; errors never.
#ifndef CLOUDGI_SERVER_SERVICE_JOB_RUNNER_H_
#define CLOUDGI_SERVER_SERVICE_JOB_RUNNER_H_

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/statusor.h"
#include "cloudgi/v1/worker.pb.h"
#include "server/service/child_process.h"
#include "server/service/job.h"
#include "server/store/store.h"

namespace cloudgi {

struct JobRunnerOptions {
  std::string worker_path;
  int max_concurrent = 1;
  int64_t address_space_bytes = 16ll << 30;
  int wall_seconds = 3600;
  int lp_num_threads = 1;                          // LP_NUM_THREADS for lavapipe in the child
  int64_t derived_cache_bytes = int64_t{2} << 30;  // the children's derived-data cache bound
  // A job whose mesh blobs are more than this reads them from the CAS as its bake needs them
  // (cloudgi-worker --stream-meshes-above-mb; server/worker/worker.h).
  int64_t stream_meshes_above_bytes = int64_t{256} << 20;
  // Bake in serving worker children (cloudgi-worker --serve) that keep their Vulkan device and
  // compiled pipelines from job to job, and keep one such child waiting for the next job: a
  // job then skips that set-up. A child is retired after kMaxJobsPerWorker jobs, half its CPU
  // limit, or a job that failed on its device's side (INTERNAL, UNAVAILABLE, UNKNOWN,
  // DATA_LOSS); one that crashes, is cancelled or times out is killed as before. false: a fresh
  // child per job.
  bool serving_workers = true;
};

class JobRunner {
 public:
  JobRunner(Store* store, JobRunnerOptions options);
  ~JobRunner();  // cancels running jobs and joins their threads
  JobRunner(const JobRunner&) = delete;
  JobRunner& operator=(const JobRunner&) = delete;

  // The memory budget of a bake that asks for none: DefaultMemoryBudget over this runner's
  // concurrent children and their address-space limit.
  int64_t DefaultMemoryBudget() const;

  // Starts `job` on its own thread; `work` is what the worker child receives.
  void Submit(std::shared_ptr<Job> job, v1::WorkerJob work);
  void Shutdown();

 private:
  void Run(const std::shared_ptr<Job>& job, const v1::WorkerJob& work);
  // Waits for a free slot; false when the job was cancelled (or the runner shut down) first.
  bool AcquireSlot(const Job& job);
  void ReleaseSlot();
  absl::StatusOr<v1::WorkerResult> Execute(Job& job, const v1::WorkerJob& work);
  absl::StatusOr<v1::WorkerResult> Attempt(Job& job, const std::string& job_file,
                                           const std::string& result_file, bool* retryable);
  absl::Status Record(const Job& job, const absl::Status& status, const Digest& result);
  // The worker child's spec with `args` after the common ones.
  ChildSpec WorkerSpec(std::vector<std::string> args) const;
  // A serving worker child and the jobs it has baked.
  struct Serving {
    std::unique_ptr<SpawnedChild> child;
    int jobs = 0;
  };
  // The waiting serving child, if one is alive.
  Serving TakeStandby();
  // Keeps `worker` as the waiting child unless it is spent or one waits already; starts a new
  // one when none waits.
  void PutBackStandby(Serving worker);
  absl::StatusOr<std::unique_ptr<SpawnedChild>> SpawnServing() const;

  Store* store_;
  const JobRunnerOptions options_;
  std::mutex mu_;
  std::condition_variable cv_;
  int running_ = 0;
  bool shutdown_ = false;
  std::vector<std::shared_ptr<Job>> active_;
  struct Worker {
    std::shared_ptr<std::atomic<bool>> done;
    std::thread thread;
  };
  std::vector<Worker> threads_;  // finished ones are joined at the next Submit
  std::mutex standby_mu_;
  Serving standby_;  // guarded by standby_mu_
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_SERVICE_JOB_RUNNER_H_
