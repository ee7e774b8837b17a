#include "server/service/bake_service.h"

#include <ctime>
#include <random>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "cloudgi_baker_hash.h"  // CLOUDGI_BAKER_SOURCE_HASH (generated)
#include "common/status_macros.h"
#include "server/service/blob_service.h"
#include "server/service/convert.h"
#include "server/service/grpc_status.h"

#ifndef CLOUDGI_BAKER_VERSION
#error "CLOUDGI_BAKER_VERSION must be defined by the build"
#endif

namespace cloudgi {
namespace {

std::string NewJobId() {
  static std::mutex mu;
  static std::random_device rd;
  std::lock_guard<std::mutex> lock(mu);
  return absl::StrFormat("%08x%08x%08x%08x", rd(), rd(), rd(), rd());
}

// Sends one job's events on one stream, counting what it sent for Done's stats.
class EventWriter {
 public:
  EventWriter(const Cas& cas, const std::string& job_id, const BakeEventSink& sink)
      : cas_(cas), job_id_(job_id), sink_(sink) {}

  absl::Status Send(v1::BakeEvent ev) {
    if (first_) ev.set_job_id(job_id_), first_ = false;
    if (!sink_.write(ev)) return absl::CancelledError("bake stream: client went away");
    return absl::OkStatus();
  }

  // `base_revision`: the bake's (BakeStats.base_revision); a lightmap reused from it leaves
  // `reused_from` empty. An unchanged lightmap's notice is only its id, its reuse and (unless
  // the client `stated` the digest it holds) its digest: the client has the rest (100 such
  // notices must not outweigh a changed lightmap).
  absl::Status SendLightmap(const v1::WorkerLightmap& lm, const std::string& known_digest,
                            bool stated, const std::string& base_revision) {
    const bool unchanged = !known_digest.empty() && known_digest == lm.digest().hash();
    v1::BakeEvent ev;
    v1::LightmapReady* ready = ev.mutable_lightmap();
    ready->set_model_id(lm.model_id());
    if (!unchanged || !stated) *ready->mutable_digest() = lm.digest();
    ready->set_unchanged(unchanged);
    if (!unchanged) {
      ready->set_width(lm.width());
      ready->set_height(lm.height());
      ready->set_encoding(v1::LIGHTMAP_ENCODING_RGB_HALF);
      ready->set_known_digest(known_digest);
    }
    ready->set_reused(lm.reused());
    if (lm.reused_from() != base_revision) ready->set_reused_from(lm.reused_from());
    ready->set_reuse_bound(lm.reuse_bound());
    RETURN_IF_ERROR(Send(std::move(ev)));
    if (unchanged) {
      ++unchanged_;
      return absl::OkStatus();
    }
    ASSIGN_OR_RETURN(std::unique_ptr<BlobReader> blob, cas_.OpenBlob(FromProto(lm.digest())));
    int64_t off = 0;
    do {
      ASSIGN_OR_RETURN(std::string data, blob->Read(off, kMaxChunkBytes));
      v1::BakeEvent cev;
      v1::LightmapChunk* chunk = cev.mutable_chunk();
      chunk->set_model_id(lm.model_id());
      chunk->set_offset(off);
      off += static_cast<int64_t>(data.size());
      bytes_ += static_cast<int64_t>(data.size());
      chunk->set_data(std::move(data));
      chunk->set_last(off >= blob->size());
      RETURN_IF_ERROR(Send(std::move(cev)));
    } while (off < blob->size());
    ++sent_;
    return absl::OkStatus();
  }

  absl::Status SendDone(const Job::View& v) {
    v1::BakeEvent ev;
    v1::BakeStats* stats = ev.mutable_done()->mutable_stats();
    stats->set_models(v.result->lightmaps_size());
    stats->set_texels(v.result->texels());
    stats->set_lightmaps_sent(sent_);
    stats->set_lightmaps_unchanged(unchanged_);
    stats->set_wall_seconds(v.wall_seconds);
    stats->set_bytes_sent(bytes_);
    stats->set_cached(v.cached);
    stats->set_models_rebaked(v.result->models_rebaked());
    stats->set_models_reused(v.result->models_reused());
    stats->set_worker_job(v.result->worker_job());
    stats->set_warm_device(v.result->warm_device());
    stats->set_base_revision(v.result->base_revision());
    stats->set_device(v.result->device());
    for (const v1::WorkerWarning& w : v.result->warnings()) {
      v1::Warning* out = ev.mutable_done()->add_warnings();
      out->set_entity_id(w.entity_id());
      out->set_message(w.message());
    }
    return Send(std::move(ev));
  }

 private:
  const Cas& cas_;
  const std::string& job_id_;
  const BakeEventSink& sink_;
  bool first_ = true;  // the stream's first event names the job
  int sent_ = 0, unchanged_ = 0;
  int64_t bytes_ = 0;
};

}  // namespace

std::string ActionKey(const std::string& revision, const BakeSettings& settings) {
  Sha256 h;
  h.Update(absl::StrCat("cloudgi-action-v1\n", revision, "\n"));
  h.Update(DeterministicBytes(ToProto(settings)));
  h.Update(absl::StrCat("\n", CLOUDGI_BAKER_VERSION, "+", CLOUDGI_BAKER_SOURCE_HASH));
  return h.FinishHex();
}

std::optional<v1::WorkerResult> BakeCore::CachedResult(const std::string& action_key) {
  absl::StatusOr<std::optional<Digest>> hit = store_->db().LookupAction(action_key);
  if (!hit.ok() || !hit->has_value()) return std::nullopt;
  absl::StatusOr<std::string> bytes = store_->cas().ReadAll((*hit)->hash, 64 << 20);
  v1::WorkerResult result;
  if (!bytes.ok() || !result.ParseFromString(*bytes)) return std::nullopt;
  for (const v1::WorkerLightmap& lm : result.lightmaps()) {
    if (!store_->cas().Has(FromProto(lm.digest()))) return std::nullopt;
  }
  return result;
}

absl::StatusOr<BakeSettings> BakeCore::Resolve(const v1::BakeSettings& wire) {
  ASSIGN_OR_RETURN(BakeSettings settings, FromProto(wire));
  // Resolved here, not in the child: the plan (tiles) depends on it, so the action key must.
  if (settings.memory_budget_bytes == 0) {
    settings.memory_budget_bytes = runner_->DefaultMemoryBudget() >> 20 << 20;
  }
  return settings;
}

std::optional<v1::WorkerResult> BakeCore::ResultOf(const std::string& revision,
                                                   BakeSettings settings) {
  if (!settings.exact) {
    if (auto r = CachedResult(ActionKey(revision, settings))) return r;
  }
  settings.exact = true;
  return CachedResult(ActionKey(revision, settings));
}

std::optional<v1::WorkerBase> BakeCore::FindBase(const std::string& scene_id,
                                                 const std::string& revision,
                                                 const BakeSettings& settings) {
  std::string at = revision;
  for (int depth = 0; depth < kMaxBaseDepth; ++depth) {
    absl::StatusOr<std::optional<RevisionRecord>> rec = store_->db().GetRevision(scene_id, at);
    if (!rec.ok() || !rec->has_value() || (*rec)->parent.empty()) return std::nullopt;
    at = (*rec)->parent;
    std::optional<v1::WorkerResult> result = ResultOf(at, settings);
    if (!result || !result->has_record()) continue;
    absl::StatusOr<std::vector<v1::Entity>> entities = scenes_->LoadEntities(scene_id, at);
    if (!entities.ok()) return std::nullopt;
    v1::WorkerBase base;
    base.set_revision(at);
    for (v1::Entity& e : *entities) *base.add_entities() = std::move(e);
    *base.mutable_result() = *std::move(result);
    return base;
  }
  return std::nullopt;
}

absl::StatusOr<KnownLightmaps> BakeCore::Known(const v1::BakeRequest& req) {
  KnownLightmaps known{{req.known().begin(), req.known().end()}, {}};
  if (req.known_revision().empty()) return known;
  ASSIGN_OR_RETURN(const BakeSettings settings, Resolve(req.settings()));
  std::optional<v1::WorkerResult> result = ResultOf(req.known_revision(), settings);
  if (!result) {
    return absl::NotFoundError(absl::StrCat("known_revision '", req.known_revision(),
                                            "' of scene '", req.scene_id(),
                                            "' has no finished bake with these settings"));
  }
  std::map<std::string, std::string> of_revision;
  for (const v1::WorkerLightmap& lm : result->lightmaps()) {
    of_revision[lm.model_id()] = lm.digest().hash();
  }
  const bool proven = req.known_fingerprint() == LightmapSetFingerprint(of_revision);
  for (const auto& [id, digest] : of_revision) {
    // The request's own entries win.
    if (known.digests.emplace(id, digest).second && !proven) known.unstated.insert(id);
  }
  return known;
}

void BakeCore::Register(const std::shared_ptr<Job>& job, JobState state) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    jobs_[job->id()] = job;
  }
  JobRecord r{job->id(), job->scene_id(), job->revision(), job->action_key(), state};
  r.created_unix = static_cast<double>(std::time(nullptr));
  if (state == JobState::kDone) r.finished_unix = r.created_unix;
  absl::Status st = store_->db().PutJob(r);
  if (!st.ok()) fprintf(stderr, "cloudgi: job %s: %s\n", job->id().c_str(), st.ToString().c_str());
}

absl::StatusOr<std::shared_ptr<Job>> BakeCore::Start(const v1::BakeRequest& req) {
  std::string revision = req.revision();
  if (revision.empty()) {
    ASSIGN_OR_RETURN(std::optional<std::string> head, store_->db().Head(req.scene_id()));
    if (!head) return absl::NotFoundError(absl::StrCat("scene '", req.scene_id(), "' not found"));
    revision = *head;
  }
  ASSIGN_OR_RETURN(const BakeSettings settings, Resolve(req.settings()));
  ASSIGN_OR_RETURN(std::vector<v1::Entity> entities,
                   scenes_->LoadEntities(req.scene_id(), revision));
  RETURN_IF_ERROR(EntitiesToScene(entities).status());
  BakeSettings exact = settings;
  exact.exact = true;
  const std::string exact_key = ActionKey(revision, exact);
  auto job = std::make_shared<Job>(NewJobId(), req.scene_id(), revision,
                                   ActionKey(revision, settings), exact_key);
  if (std::optional<v1::WorkerResult> cached = ResultOf(revision, settings)) {
    job->Finish(absl::OkStatus(), std::move(cached), /*cached=*/true);
    Register(job, JobState::kDone);
    return job;
  }
  Register(job, JobState::kQueued);
  v1::WorkerJob work;
  work.set_job_id(job->id());
  for (v1::Entity& e : entities) *work.add_entities() = std::move(e);
  *work.mutable_settings() = ToProto(settings);
  if (!settings.exact) {
    if (std::optional<v1::WorkerBase> base = FindBase(req.scene_id(), revision, settings)) {
      *work.mutable_base() = *std::move(base);
    }
  }
  runner_->Submit(job, std::move(work));
  return job;
}

absl::StatusOr<std::shared_ptr<Job>> BakeCore::JobFromRecord(const JobRecord& rec) {
  auto job = std::make_shared<Job>(rec.id, rec.scene_id, rec.revision, rec.action_key);
  switch (rec.state) {
    case JobState::kDone: {
      absl::StatusOr<std::string> bytes = store_->cas().ReadAll(rec.result.hash, 64 << 20);
      v1::WorkerResult result;
      if (!bytes.ok() || !result.ParseFromString(*bytes)) {
        return absl::DataLossError(absl::StrCat("job '", rec.id, "': result is gone"));
      }
      job->Finish(absl::OkStatus(), std::move(result), false);
      break;
    }
    case JobState::kFailed:
    case JobState::kCancelled:
      job->Finish(absl::Status(static_cast<absl::StatusCode>(rec.error_code), rec.error),
                  std::nullopt, false);
      break;
    case JobState::kQueued:
    case JobState::kRunning:
      job->Finish(absl::AbortedError(absl::StrCat(
                      "job '", rec.id, "' was interrupted by a server restart; start it again")),
                  std::nullopt, false);
      break;
  }
  return job;
}

absl::StatusOr<std::shared_ptr<Job>> BakeCore::Find(const std::string& job_id) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = jobs_.find(job_id);
    if (it != jobs_.end()) return it->second;
  }
  ASSIGN_OR_RETURN(std::optional<JobRecord> rec, store_->db().GetJob(job_id));
  if (!rec) return absl::NotFoundError(absl::StrCat("bake job '", job_id, "' not found"));
  ASSIGN_OR_RETURN(std::shared_ptr<Job> job, JobFromRecord(*rec));
  std::lock_guard<std::mutex> lock(mu_);
  return jobs_.emplace(job_id, job).first->second;
}

absl::StatusOr<bool> BakeCore::Cancel(const std::string& job_id) {
  ASSIGN_OR_RETURN(std::shared_ptr<Job> job, Find(job_id));
  return job->RequestCancel();
}

absl::Status BakeCore::Stream(const Job& job, const KnownLightmaps& known,
                              const BakeEventSink& sink) {
  EventWriter out(store_->cas(), job.id(), sink);
  uint64_t seen = 0;
  // Progress goes out at most every kProgressInterval (a bake reports every model's stages; the
  // client shows the latest): the first, a bake-level stage (setup, plan, shadows, tile, ...),
  // a finished tile and the end at once, per-model and per-bounce updates once the interval has
  // passed (the wait's timeout brings the latest out if nothing newer comes).
  constexpr auto kProgressInterval = std::chrono::milliseconds(250);
  std::optional<v1::Progress> sent;
  auto sent_at = std::chrono::steady_clock::now();
  bool pending = false;
  while (true) {
    const Job::View v = job.WaitNewer(seen, std::chrono::milliseconds(100));
    if (sink.client_gone && sink.client_gone()) {
      return absl::CancelledError("bake stream: client went away");
    }
    if (v.version == seen && !pending) continue;
    seen = v.version;
    const auto now = std::chrono::steady_clock::now();
    static const std::set<std::string> kFrequent = {"gbuffer", "direct", "gutter",     "readback",
                                                    "octree",  "gather", "interpolate"};
    pending = !v.finished && sent && sent->tiles_done() == v.progress.tiles_done() &&
              (kFrequent.count(v.progress.stage()) || v.progress.stage() == sent->stage()) &&
              now - sent_at < kProgressInterval;
    if (pending) continue;
    // Always at least one progress event, so every stream's first event names the job.
    v1::BakeEvent ev;
    *ev.mutable_progress() = v.progress;
    RETURN_IF_ERROR(out.Send(std::move(ev)));
    sent = v.progress, sent_at = now;
    if (!v.finished) continue;
    if (!v.status.ok()) return v.status;
    for (const v1::WorkerLightmap& lm : v.result->lightmaps()) {
      auto it = known.digests.find(lm.model_id());
      RETURN_IF_ERROR(out.SendLightmap(lm, it != known.digests.end() ? it->second : std::string(),
                                       !known.unstated.count(lm.model_id()),
                                       v.result->base_revision()));
    }
    return out.SendDone(v);
  }
}

namespace {

BakeEventSink SinkFor(grpc::ServerContext* ctx, grpc::ServerWriter<v1::BakeEvent>* writer) {
  return BakeEventSink{[writer](const v1::BakeEvent& ev) { return writer->Write(ev); },
                       [ctx] { return ctx->IsCancelled(); }};
}

}  // namespace

grpc::Status BakeServiceImpl::StartBake(grpc::ServerContext* ctx, const v1::BakeRequest* req,
                                        grpc::ServerWriter<v1::BakeEvent>* writer) {
  absl::StatusOr<KnownLightmaps> known = core_->Known(*req);
  if (!known.ok()) return ToGrpcStatus(known.status());
  absl::StatusOr<std::shared_ptr<Job>> job = core_->Start(*req);
  if (!job.ok()) return ToGrpcStatus(job.status());
  return ToGrpcStatus(core_->Stream(**job, *known, SinkFor(ctx, writer)));
}

grpc::Status BakeServiceImpl::WatchBake(grpc::ServerContext* ctx, const v1::WatchBakeRequest* req,
                                        grpc::ServerWriter<v1::BakeEvent>* writer) {
  absl::StatusOr<std::shared_ptr<Job>> job = core_->Find(req->job_id());
  if (!job.ok()) return ToGrpcStatus(job.status());
  const KnownLightmaps known{{req->known().begin(), req->known().end()}, {}};
  return ToGrpcStatus(core_->Stream(**job, known, SinkFor(ctx, writer)));
}

grpc::Status BakeServiceImpl::CancelBake(grpc::ServerContext*, const v1::CancelBakeRequest* req,
                                         v1::CancelBakeResponse* resp) {
  absl::StatusOr<bool> cancelled = core_->Cancel(req->job_id());
  if (cancelled.ok()) resp->set_cancelled(*cancelled);
  return ToGrpcStatus(cancelled.status());
}

}  // namespace cloudgi
