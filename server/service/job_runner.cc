#include "server/service/job_runner.h"

#include <signal.h>

#include <algorithm>
#include <ctime>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/machine.h"
#include "common/status_macros.h"
#include "server/service/convert.h"
#include "server/worker/protocol.h"

namespace cloudgi {
namespace {

constexpr int kMaxAttempts = 2;  // a crashed child is retried once
constexpr int64_t kMaxResultBytes = 64 << 20;
constexpr int kMaxJobsPerWorker = 64;  // a serving child's jobs before it is replaced

v1::Progress ToProgress(const WorkerProgressLine& line, double elapsed) {
  v1::Progress p;
  p.set_stage(line.stage);
  p.set_fraction(line.fraction);
  p.set_message(line.message);
  p.set_tiles_done(line.tiles_done);
  p.set_tiles_total(line.tiles_total);
  // A linear extrapolation; too noisy to show before 5% of the bake.
  p.set_eta_seconds(line.fraction > 0.05 ? elapsed * (1 - line.fraction) / line.fraction : -1);
  return p;
}

// What a failed child means for the job.
absl::Status ChildFailure(const ChildExit& exit, int wall_limit, bool* retryable) {
  *retryable = false;
  if (exit.kill_requested) return absl::CancelledError("bake cancelled");
  if (exit.timed_out) {
    return absl::DeadlineExceededError(absl::StrCat("bake worker exceeded its wall-clock limit of ",
                                                    wall_limit, " s and was killed"));
  }
  if (!exit.exited && (exit.term_signal == SIGXCPU || exit.term_signal == SIGKILL)) {
    return absl::ResourceExhaustedError(
        absl::StrCat("bake worker ", exit.Describe(), ": CPU or memory limit reached"));
  }
  if (exit.exited) {
    if (std::optional<absl::Status> st = ParseErrorLine(exit.LastStderrLine())) return *st;
  }
  *retryable = true;
  const std::string last = exit.LastStderrLine();
  return absl::InternalError(
      absl::StrCat("bake worker ", exit.Describe(), last.empty() ? "" : ": ", last));
}

}  // namespace

JobRunner::JobRunner(Store* store, JobRunnerOptions options)
    : store_(store), options_(std::move(options)) {
  PutBackStandby(Serving());  // warm one now, for the first job
}

JobRunner::~JobRunner() { Shutdown(); }

void JobRunner::Shutdown() {
  std::vector<Worker> threads;
  {
    std::lock_guard<std::mutex> lock(mu_);
    shutdown_ = true;
    for (const auto& job : active_) job->RequestCancel();
    threads.swap(threads_);
    cv_.notify_all();
  }
  for (Worker& w : threads) w.thread.join();
  std::lock_guard<std::mutex> lock(standby_mu_);
  standby_ = Serving();  // killed and reaped
}

ChildSpec JobRunner::WorkerSpec(std::vector<std::string> args) const {
  ChildSpec spec;
  spec.path = options_.worker_path;
  spec.args = {"--store",
               store_->dir(),
               "--derived-cache-mb",
               absl::StrCat(options_.derived_cache_bytes >> 20),
               "--stream-meshes-above-mb",
               absl::StrCat(options_.stream_meshes_above_bytes >> 20)};
  spec.args.insert(spec.args.end(), args.begin(), args.end());
  spec.env = {{"LP_NUM_THREADS", absl::StrCat(std::max(1, options_.lp_num_threads))}};
  spec.address_space_bytes = options_.address_space_bytes;
  // CPU time counts every thread: allow the wall budget on each of the worker's threads.
  spec.cpu_seconds =
      static_cast<int64_t>(options_.wall_seconds) * (std::max(1, options_.lp_num_threads) + 1);
  spec.wall_seconds = options_.wall_seconds;
  return spec;
}

absl::StatusOr<std::unique_ptr<SpawnedChild>> JobRunner::SpawnServing() const {
  ChildSpec spec = WorkerSpec({"--serve"});
  spec.stdin_pipe = true;
  return SpawnChild(spec);
}

JobRunner::Serving JobRunner::TakeStandby() {
  std::lock_guard<std::mutex> lock(standby_mu_);
  Serving worker = std::move(standby_);
  standby_ = Serving();
  if (worker.child && !worker.child->Running()) worker = Serving();  // it died waiting: reaped
  return worker;
}

void JobRunner::PutBackStandby(Serving worker) {
  if (!options_.serving_workers) return;
  {
    std::lock_guard<std::mutex> state(mu_);
    if (shutdown_) return;
  }
  // Spent: it has baked enough jobs, or used half the CPU time its limit allows.
  const double limit = static_cast<double>(WorkerSpec({}).cpu_seconds);
  if (worker.child && (worker.jobs >= kMaxJobsPerWorker || !worker.child->Running() ||
                       worker.child->CpuSeconds() > 0.5 * limit)) {
    worker = Serving();
  }
  std::lock_guard<std::mutex> lock(standby_mu_);
  if (standby_.child && standby_.child->Running()) return;  // one waits already: drop this one
  if (!worker.child) {
    absl::StatusOr<std::unique_ptr<SpawnedChild>> child = SpawnServing();
    if (!child.ok()) {
      fprintf(stderr, "cloudgi: no standby worker: %s\n", child.status().ToString().c_str());
      return;
    }
    worker.child = *std::move(child);
  }
  standby_ = std::move(worker);
}

int64_t JobRunner::DefaultMemoryBudget() const {
  return cloudgi::DefaultMemoryBudget(options_.address_space_bytes, options_.max_concurrent);
}

void JobRunner::Submit(std::shared_ptr<Job> job, v1::WorkerJob work) {
  std::lock_guard<std::mutex> lock(mu_);
  if (shutdown_) {
    job->Finish(absl::UnavailableError("server is shutting down"), std::nullopt, false);
    return;
  }
  for (auto it = threads_.begin(); it != threads_.end();) {
    if (it->done->load()) {
      it->thread.join();
      it = threads_.erase(it);
    } else {
      ++it;
    }
  }
  active_.push_back(job);
  auto done = std::make_shared<std::atomic<bool>>(false);
  threads_.push_back(Worker{done, std::thread([this, job, done, work = std::move(work)] {
                              Run(job, work);
                              done->store(true);
                            })});
}

bool JobRunner::AcquireSlot(const Job& job) {
  std::unique_lock<std::mutex> lock(mu_);
  while (running_ >= std::max(1, options_.max_concurrent)) {
    if (shutdown_ || job.cancel_requested()) return false;
    cv_.wait_for(lock, std::chrono::milliseconds(100));
  }
  if (shutdown_ || job.cancel_requested()) return false;
  ++running_;
  return true;
}

void JobRunner::ReleaseSlot() {
  std::lock_guard<std::mutex> lock(mu_);
  --running_;
  cv_.notify_all();
}

void JobRunner::Run(const std::shared_ptr<Job>& job, const v1::WorkerJob& work) {
  absl::StatusOr<v1::WorkerResult> result = absl::CancelledError("bake cancelled");
  if (AcquireSlot(*job)) {
    result = Execute(*job, work);
    ReleaseSlot();
  }
  Digest result_blob;
  absl::Status st = result.status();
  if (st.ok()) {
    // Cache only a complete, verified result: every lightmap it names must be in the CAS.
    for (const v1::WorkerLightmap& lm : result->lightmaps()) {
      if (!store_->cas().Has(FromProto(lm.digest()))) {
        st = absl::InternalError(absl::StrCat("bake worker reported lightmap of model '",
                                              lm.model_id(), "' but did not store it"));
      }
    }
  }
  if (st.ok()) {
    absl::StatusOr<Digest> put = store_->cas().Put(DeterministicBytes(*result));
    st = put.status();
    if (put.ok()) result_blob = *put;
    if (st.ok()) st = store_->db().PutAction(job->action_key(), result_blob);
    // A result that reused nothing is exact: an --exact bake of the revision may have it too.
    if (st.ok() && result->models_reused() == 0 && !job->exact_key().empty() &&
        job->exact_key() != job->action_key()) {
      st = store_->db().PutAction(job->exact_key(), result_blob);
    }
  }
  absl::Status rec = Record(*job, st, result_blob);
  if (!rec.ok())
    fprintf(stderr, "cloudgi: job %s: %s\n", job->id().c_str(), rec.ToString().c_str());
  if (st.ok()) {
    job->Finish(st, *std::move(result), false);
  } else {
    job->Finish(st, std::nullopt, false);
  }
  std::lock_guard<std::mutex> lock(mu_);
  active_.erase(std::remove(active_.begin(), active_.end(), job), active_.end());
}

absl::Status JobRunner::Record(const Job& job, const absl::Status& status, const Digest& result) {
  JobRecord r;
  r.id = job.id();
  r.scene_id = job.scene_id();
  r.revision = job.revision();
  r.action_key = job.action_key();
  r.state = status.ok()                 ? JobState::kDone
            : absl::IsCancelled(status) ? JobState::kCancelled
                                        : JobState::kFailed;
  r.error = std::string(status.message());
  r.error_code = static_cast<int>(status.code());
  r.result = result;
  r.created_unix = static_cast<double>(std::time(nullptr)) - job.Elapsed();
  r.finished_unix = static_cast<double>(std::time(nullptr));
  return store_->db().PutJob(r);
}

absl::StatusOr<v1::WorkerResult> JobRunner::Execute(Job& job, const v1::WorkerJob& work) {
  const std::string dir = absl::StrCat(store_->dir(), "/jobs/", job.id());
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("create job dir '", dir, "': ", ec.message()));
  const std::string job_file = dir + "/job.pb", result_file = dir + "/result.pb";
  RETURN_IF_ERROR(WriteFileAtomic(job_file, DeterministicBytes(work)));
  absl::StatusOr<v1::WorkerResult> result;
  for (int attempt = 1; attempt <= kMaxAttempts; ++attempt) {
    bool retryable = false;
    result = Attempt(job, job_file, result_file, &retryable);
    if (result.ok() || !retryable) break;
    fprintf(stderr, "cloudgi: job %s attempt %d: %s\n", job.id().c_str(), attempt,
            result.status().ToString().c_str());
    if (attempt < kMaxAttempts) {
      v1::Progress p;
      p.set_stage("retry");
      p.set_eta_seconds(-1);
      p.set_message(absl::StrCat("retrying after: ", result.status().message()));
      job.SetProgress(p);
    }
  }
  std::filesystem::remove_all(dir, ec);  // the inputs live in the CAS; the files were a hand-off
  return result;
}

absl::StatusOr<v1::WorkerResult> JobRunner::Attempt(Job& job, const std::string& job_file,
                                                    const std::string& result_file,
                                                    bool* retryable) {
  std::error_code ec;
  std::filesystem::remove(result_file, ec);
  const ChildSpec spec = WorkerSpec({"--job", job_file, "--result", result_file});
  auto on_line = [&job](absl::string_view line) {
    if (auto p = ParseProgressLine(line)) job.SetProgress(ToProgress(*p, job.Elapsed()));
  };
  // The waiting serving child, else one started now (it warms up first), told the job on
  // stdin; or, without serving children, a child for this job alone.
  Serving worker;
  if (options_.serving_workers) {
    worker = TakeStandby();
    const std::string paths = absl::StrCat(job_file, "\n", result_file, "\n");
    if (worker.child && !worker.child->Send(paths).ok()) worker = Serving();
    if (!worker.child) {
      ASSIGN_OR_RETURN(worker.child, SpawnServing());
      RETURN_IF_ERROR(worker.child->Send(paths));
    }
  } else {
    ASSIGN_OR_RETURN(worker.child, SpawnChild(spec));
  }
  const ChildExit exit = WatchChild(
      *worker.child, spec.wall_seconds, on_line, [&job] { return job.cancel_requested(); },
      options_.serving_workers ? IsEndOfJobLine : nullptr);
  if (exit.job_ended) {
    ++worker.jobs;
    const std::optional<absl::Status> st = ParseErrorLine(exit.end_line);
    // A job that failed on the device's side (not on its scene or its limits) may have left the
    // warm device broken: that child is replaced.
    const bool device_trouble = st && (absl::IsInternal(*st) || absl::IsUnavailable(*st) ||
                                       absl::IsUnknown(*st) || absl::IsDataLoss(*st));
    PutBackStandby(device_trouble ? Serving() : std::move(worker));
    if (st) return *st;
  } else {
    worker = Serving();
    PutBackStandby(Serving());  // a new waiting child in its place
    // A serving child that exits has not finished its job, whatever its exit status.
    if (!exit.exited || exit.exit_code != 0 || exit.kill_requested || exit.timed_out ||
        options_.serving_workers) {
      return ChildFailure(exit, options_.wall_seconds, retryable);
    }
  }
  absl::StatusOr<std::string> bytes = ReadFile(result_file, kMaxResultBytes);
  v1::WorkerResult result;
  if (!bytes.ok() || !result.ParseFromString(*bytes)) {
    *retryable = true;
    return absl::InternalError("bake worker exited 0 without a readable result file");
  }
  return result;
}

}  // namespace cloudgi
