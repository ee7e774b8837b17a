#include "server/service/job.h"

namespace cloudgi {

Job::Job(std::string id, std::string scene_id, std::string revision, std::string action_key,
         std::string exact_key)
    : id_(std::move(id)),
      scene_id_(std::move(scene_id)),
      revision_(std::move(revision)),
      action_key_(std::move(action_key)),
      exact_key_(std::move(exact_key)) {
  state_.progress.set_stage("queued");
  state_.progress.set_eta_seconds(-1);
  state_.version = 1;
}

void Job::SetProgress(const v1::Progress& p) {
  std::lock_guard<std::mutex> lock(mu_);
  if (state_.finished) return;
  state_.progress = p;
  ++state_.version;
  cv_.notify_all();
}

void Job::Finish(absl::Status status, std::optional<v1::WorkerResult> result, bool cached) {
  std::lock_guard<std::mutex> lock(mu_);
  if (state_.finished) return;
  state_.finished = true;
  state_.status = std::move(status);
  state_.result = std::move(result);
  state_.cached = cached;
  state_.wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  if (state_.status.ok()) {
    state_.progress.set_stage("done");
    state_.progress.set_fraction(1.0);
    state_.progress.set_eta_seconds(0);
  }
  ++state_.version;
  cv_.notify_all();
}

Job::View Job::WaitNewer(uint64_t seen, std::chrono::milliseconds timeout) const {
  std::unique_lock<std::mutex> lock(mu_);
  cv_.wait_for(lock, timeout, [&] { return state_.version != seen; });
  return state_;
}

bool Job::RequestCancel() {
  std::lock_guard<std::mutex> lock(mu_);
  if (state_.finished) return false;
  cancel_ = true;
  cv_.notify_all();
  return true;
}

bool Job::cancel_requested() const {
  std::lock_guard<std::mutex> lock(mu_);
  return cancel_;
}

double Job::Elapsed() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

}  // namespace cloudgi
