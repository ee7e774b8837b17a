// Client::Bake: a StartBake stream (re-attached with WatchBake when it breaks) -> verified
// lightmaps -> EXR files + lightmaps.json.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <future>
#include <thread>

#include "absl/strings/str_cat.h"
#include "client/client.h"
#include "client/file_names.h"
#include "common/digest.h"
#include "common/status_macros.h"
#include "server/service/convert.h"

namespace cloudgi {
namespace fs = std::filesystem;
namespace {

constexpr int kMaxReattaches = 3;
constexpr auto kReattachBackoff = std::chrono::milliseconds(200);  // doubles per try

// What a broken connection ends a stream with. A job's own UNAVAILABLE or INTERNAL end (no
// Vulkan device, a dead worker) looks the same at first; a re-attach then shows it: WatchBake
// replays a failed job as its last progress and the same status.
bool MayBeTransport(grpc::StatusCode code) {
  return code == grpc::StatusCode::UNAVAILABLE || code == grpc::StatusCode::INTERNAL;
}

bool SameStatus(const grpc::Status& a, const grpc::Status& b) {
  return a.error_code() == b.error_code() && a.error_message() == b.error_message();
}

ProgressUpdate ToUpdate(const v1::Progress& p) {
  return {p.fraction(), p.stage(), p.message(), p.eta_seconds(), p.tiles_done(), p.tiles_total()};
}

// How one stream ended: `local` = an event the client rejected (the stream is then cancelled),
// `remote` = the status the stream finished with.
struct StreamEnd {
  absl::Status local;
  grpc::Status remote;
  int events = 0;
  bool results = false;  // a lightmap, chunk or Done came
};

StreamEnd ReadStream(grpc::ClientContext& ctx, grpc::ClientReader<v1::BakeEvent>& reader,
                     LightmapCollector& collector, const ProgressFn& progress,
                     std::string& job_id) {
  StreamEnd end;
  v1::BakeEvent event;
  while (end.local.ok() && reader.Read(&event)) {
    ++end.events;
    collector.CountEvent(event);
    end.results = end.results || (!event.has_progress() && !event.has_warning());
    // The first event names the job; later ones name it or leave it empty.
    if (job_id.empty()) job_id = event.job_id();
    if (job_id.empty()) {
      end.local = absl::DataLossError("bake stream: its first event names no job");
    } else if (!event.job_id().empty() && event.job_id() != job_id) {
      end.local = absl::DataLossError(absl::StrCat("bake stream: an event of job '", event.job_id(),
                                                   "' in job '", job_id, "'"));
    } else {
      end.local = collector.OnEvent(event, progress);
    }
  }
  if (!end.local.ok()) ctx.TryCancel();  // Finish() then reports CANCELLED, which we ignore
  end.remote = reader.Finish();
  return end;
}

// The output folder of one bake: what it holds before (verified against its manifest, so it
// can be `known`), and the files and manifest written after.
class OutputFolder {
 public:
  OutputFolder(const ImportedScene& scene, const std::string& out_dir)
      : out_dir_(out_dir), old_(ReadManifest(out_dir)) {
    if (old_.ok()) {
      // The request states what the manifest lists and the folder has a file for. The files are
      // read back and checked against their digests meanwhile, while the server bakes: one that
      // fails is fetched (Write) if the server reports it unchanged.
      for (const ManifestEntry& e : old_->models) {
        std::error_code ec;
        if (IsOutputFile(e.file) && fs::is_regular_file(fs::path(out_dir) / e.file, ec)) {
          claimed_[e.model_id] = e.digest;
        }
      }
      verifying_ = std::async(std::launch::async, [out_dir, manifest = *old_] {
        return VerifiedLightmaps(out_dir, manifest);
      });
    }
    std::vector<std::string> ids;
    for (const auto& [id, model] : scene.scene.models) ids.push_back(id);
    stems_ = AssignFileStems(ids);
  }

  std::set<std::string> Models() const {
    std::set<std::string> ids;
    for (const auto& [id, stem] : stems_) ids.insert(id);
    return ids;
  }
  std::map<std::string, std::string> Known() const { return claimed_; }
  // The revision whose bake the folder holds whole (a file for every lightmap its manifest
  // lists), for BakeRequest.known_revision; empty otherwise.
  std::string WholeRevision() const {
    if (!old_.ok() || old_->revision.empty() || claimed_.size() != old_->models.size()) return "";
    return old_->revision;
  }
  // An unchanged lightmap the folder does not hold as the server has it: `fetch` reads it.
  using FetchFn = std::function<absl::StatusOr<Lightmap>(const v1::LightmapReady&)>;

  // Writes the lightmaps that changed, the manifest, and removes files of models now gone.
  absl::Status Write(const std::string& scene_id, const std::string& revision,
                     LightmapCollector& collector, const FetchFn& fetch, BakeResult& result);

 private:
  // Enters the lightmap in `result`; one whose file must be (re)written goes on `writes`.
  void Store(const v1::LightmapReady& ready, Lightmap lm, BakeResult& result,
             std::vector<std::pair<const Lightmap*, std::string>>& writes);

  std::string out_dir_;
  absl::StatusOr<Manifest> old_;
  std::map<std::string, std::string> claimed_;  // model id -> digest hash: manifest + file
  std::future<std::map<std::string, ExistingLightmap>> verifying_;
  std::map<std::string, ExistingLightmap> existing_;  // verified, once Write has waited for it
  std::map<std::string, std::string> stems_;
};

void OutputFolder::Store(const v1::LightmapReady& ready, Lightmap lm, BakeResult& result,
                         std::vector<std::pair<const Lightmap*, std::string>>& writes) {
  const std::string& id = ready.model_id();
  const std::string file = LightmapFile(stems_.at(id));
  auto it = existing_.find(id);
  const bool same = it != existing_.end() && it->second.file == file &&
                    it->second.digest.hash == ready.digest().hash() &&
                    fs::exists(fs::path(out_dir_) / file);
  ManifestEntry& entry = result.manifest.models.emplace_back(
      ManifestEntry{id, file, lm.width, lm.height, ready.digest().hash()});
  if (ready.reused()) {  // empty: reused from the bake's base revision
    entry.reused_from =
        ready.reused_from().empty() ? result.stats.base_revision() : ready.reused_from();
    entry.reuse_bound = ready.reuse_bound();
  }
  lm.model_id = id;
  Lightmap& stored = result.lightmaps[id] = std::move(lm);
  if (same) {
    result.files_kept += 1;
  } else {
    writes.emplace_back(&stored, (fs::path(out_dir_) / file).string());
    result.files_written += 1;
  }
}

absl::Status OutputFolder::Write(const std::string& scene_id, const std::string& revision,
                                 LightmapCollector& collector, const FetchFn& fetch,
                                 BakeResult& result) {
  if (verifying_.valid()) existing_ = verifying_.get();
  result.stats = collector.done().stats();
  std::vector<std::pair<const Lightmap*, std::string>> writes;  // EXRs to (re)write
  for (auto& [id, got] : collector.TakeReceived()) {            // by model id: the manifest's order
    // An unchanged lightmap is the verified file `known` came from, else (known_revision
    // vouched for a copy the folder lacks) read from the server's store.
    auto it = existing_.find(id);
    Lightmap lm;
    if (got.lightmap) {
      lm = *std::move(got.lightmap);
    } else if (it != existing_.end() && it->second.digest.hash == got.ready.digest().hash()) {
      lm = it->second.lightmap;
    } else {
      // A notice that left its digest to the one we stated has no size: the manifest's width and
      // height give it (the encoding's size is fixed by them).
      v1::LightmapReady ready = got.ready;
      if (ready.digest().size() == 0 && old_.ok()) {
        for (const ManifestEntry& e : old_->models) {
          if (e.model_id == id && e.digest == ready.digest().hash()) {
            ready.mutable_digest()->set_size(EncodedLightmapBytes(e.width, e.height));
          }
        }
      }
      ASSIGN_OR_RETURN(lm, fetch(ready));
    }
    Store(got.ready, std::move(lm), result, writes);
  }
  std::vector<absl::Status> written(writes.size());
  ForEachInParallel(writes.size(), [&](size_t i) {
    written[i] = WriteLightmapExrAtomically(*writes[i].first, writes[i].second);
  });
  for (const absl::Status& st : written) RETURN_IF_ERROR(st);
  Manifest& m = result.manifest;
  m.scene_id = scene_id;
  m.revision = revision;
  for (const auto& [entity, message] : collector.warnings())
    m.warnings.push_back({entity, message});
  result.stats = collector.done().stats();
  m.base_revision = result.stats.base_revision();
  m.models_rebaked = result.stats.models_rebaked();
  m.models_reused = result.stats.models_reused();
  RETURN_IF_ERROR(WriteManifest(out_dir_, m));
  // Remove lightmaps of models that left the scene (only files our own manifest listed).
  std::set<std::string> current;
  for (const ManifestEntry& e : m.models) current.insert(e.file);
  if (old_.ok()) {
    for (const ManifestEntry& e : old_->models) {
      const bool ours =
          e.file.rfind(absl::StrCat(kLightmapDir, "/"), 0) == 0 && IsOutputFile(e.file);
      std::error_code ec;
      if (ours && current.count(e.file) == 0) fs::remove(fs::path(out_dir_) / e.file, ec);
    }
  }
  return absl::OkStatus();
}

}  // namespace

LightmapCollector::LightmapCollector(std::set<std::string> models,
                                     std::map<std::string, std::string> known, bool known_revision)
    : models_(std::move(models)), known_(std::move(known)), known_revision_(known_revision) {}

std::map<std::string, std::string> LightmapCollector::Known() const {
  std::map<std::string, std::string> known = known_;
  for (const auto& [id, got] : received_) known[id] = got.ready.digest().hash();
  return known;
}

void LightmapCollector::CountRequest(const google::protobuf::Message& request) {
  request_bytes_ += static_cast<int64_t>(request.ByteSizeLong());
}

void LightmapCollector::CountResponse(const google::protobuf::Message& response) {
  event_bytes_ += static_cast<int64_t>(response.ByteSizeLong());
}

void LightmapCollector::CountEvent(const v1::BakeEvent& ev) {
  const auto n = static_cast<int64_t>(ev.ByteSizeLong());
  event_bytes_ += n;
  // The oneof's field name ("progress", "lightmap", "chunk", ...): the event's kind.
  const google::protobuf::FieldDescriptor* field =
      v1::BakeEvent::descriptor()->FindFieldByNumber(static_cast<int>(ev.event_case()));
  event_bytes_by_kind_[field != nullptr ? field->name() : "unset"] += n;
}

absl::Status LightmapCollector::OnEvent(const v1::BakeEvent& ev, const ProgressFn& progress) {
  switch (ev.event_case()) {
    case v1::BakeEvent::kProgress:
      if (progress) progress(ToUpdate(ev.progress()));
      return absl::OkStatus();
    case v1::BakeEvent::kLightmap:
      return OnReady(ev.lightmap());
    case v1::BakeEvent::kChunk:
      return OnChunk(ev.chunk());
    case v1::BakeEvent::kWarning:
      warnings_.insert({ev.warning().entity_id(), ev.warning().message()});
      return absl::OkStatus();
    case v1::BakeEvent::kDone:
      done_ = ev.done();
      for (const v1::Warning& w : done_->warnings()) warnings_.insert({w.entity_id(), w.message()});
      return absl::OkStatus();
    case v1::BakeEvent::EVENT_NOT_SET:
      break;
  }
  return absl::OkStatus();
}

absl::Status LightmapCollector::OnReady(const v1::LightmapReady& notice) {
  const std::string& id = notice.model_id();
  // An unchanged notice without a digest means the one we stated for the model: what we
  // received of it before a re-attach, else what we held.
  v1::LightmapReady filled;
  if (notice.unchanged() && notice.digest().hash().empty()) {
    auto got = received_.find(id);
    auto held = known_.find(id);
    const std::string* stated = got != received_.end() ? &got->second.ready.digest().hash()
                                : held != known_.end() ? &held->second
                                                       : nullptr;
    if (stated == nullptr) {
      return absl::DataLossError(absl::StrCat("server reported model '", id,
                                              "' unchanged without its digest, but we hold none"));
    }
    filled = notice;
    filled.mutable_digest()->set_hash(*stated);
  }
  const v1::LightmapReady& ready = filled.has_digest() ? filled : notice;
  if (pending_) {
    return absl::DataLossError(absl::StrCat("lightmap for model '", pending_->model_id(),
                                            "' ended before its last chunk"));
  }
  if (models_.count(id) == 0) {
    return absl::DataLossError(absl::StrCat("server sent a lightmap for unknown model '", id, "'"));
  }
  const std::string& hash = ready.digest().hash();
  if (ready.unchanged()) {
    auto got = received_.find(id);
    if (got != received_.end() && got->second.ready.digest().hash() == hash) {
      return absl::OkStatus();  // received before a re-attach
    }
    // With known_revision the server vouches for it: the revision's bake has this digest (a
    // local copy that differs is fetched by the caller, Client::Bake).
    auto it = known_.find(id);
    const bool held = (it != known_.end() && it->second == hash) || known_revision_;
    if (!held) {
      return absl::DataLossError(
          absl::StrCat("server reported model '", id, "' unchanged, but its digest is not ours"));
    }
    received_[id] = Received{ready, std::nullopt};
    return absl::OkStatus();
  }
  if (ready.encoding() != v1::LIGHTMAP_ENCODING_RGB_HALF) {
    return absl::DataLossError(absl::StrCat("lightmap for model '", id, "': unknown encoding ",
                                            static_cast<int>(ready.encoding())));
  }
  pending_ = ready;
  bytes_.clear();
  return absl::OkStatus();
}

absl::Status LightmapCollector::OnChunk(const v1::LightmapChunk& chunk) {
  if (!pending_ || chunk.model_id() != pending_->model_id() ||
      chunk.offset() != static_cast<int64_t>(bytes_.size())) {
    return absl::DataLossError(absl::StrCat("unexpected lightmap chunk for model '",
                                            chunk.model_id(), "' at offset ", chunk.offset()));
  }
  const Digest digest = FromProto(pending_->digest());
  if (static_cast<int64_t>(bytes_.size() + chunk.data().size()) > digest.size) {
    return absl::DataLossError(
        absl::StrCat("lightmap for model '", chunk.model_id(), "' exceeds its declared size"));
  }
  bytes_ += chunk.data();
  bytes_received_ += static_cast<int64_t>(chunk.data().size());
  if (!chunk.last()) return absl::OkStatus();
  const v1::LightmapReady ready = *std::move(pending_);
  pending_.reset();
  const std::string& id = ready.model_id();
  if (DigestOf(bytes_) != digest) {
    return absl::DataLossError(absl::StrCat("lightmap for model '", id, "': digest mismatch"));
  }
  ASSIGN_OR_RETURN(Lightmap lm, DecodeLightmap(bytes_, id));
  if (LightmapDigest(lm) != digest) {  // bytes that decode but are not canonical
    return absl::DataLossError(absl::StrCat("lightmap for model '", id, "': not canonical"));
  }
  if (lm.width != ready.width() || lm.height != ready.height()) {
    return absl::DataLossError(absl::StrCat("lightmap for model '", id, "' is ", lm.width, "x",
                                            lm.height, ", announced as ", ready.width(), "x",
                                            ready.height()));
  }
  received_[id] = Received{ready, std::move(lm)};
  return absl::OkStatus();
}

absl::Status LightmapCollector::CheckComplete() const {
  if (pending_) {
    return absl::DataLossError(absl::StrCat("lightmap for model '", pending_->model_id(),
                                            "' ended before its last chunk"));
  }
  if (!done_) return absl::DataLossError("the bake stream ended without a Done event");
  for (const std::string& id : models_) {
    if (received_.count(id) == 0) {
      return absl::DataLossError(
          absl::StrCat("the bake returned no lightmap for model '", id, "'"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<int> Client::StreamBake(const v1::BakeRequest& request, LightmapCollector& collector,
                                       const ProgressFn& progress, std::string& job_id) {
  v1::BakeRequest req = request;
  // With known_revision the server knows what the client holds: `known` stays as the caller
  // gave it (WatchBake, which has no known_revision, sends everything).
  if (req.known_revision().empty()) {
    req.clear_known();
    for (const auto& [id, hash] : collector.Known()) (*req.mutable_known())[id] = hash;
  }
  job_id.clear();
  collector.CountRequest(req);
  StreamEnd end;
  {
    grpc::ClientContext ctx;  // no deadline: a bake takes as long as it takes
    std::unique_ptr<grpc::ClientReader<v1::BakeEvent>> reader = bakes_->StartBake(&ctx, req);
    end = ReadStream(ctx, *reader, collector, progress, job_id);
  }
  int reattaches = 0;
  bool job_end = false;  // a watch replayed the job's progress and the same status
  while (end.local.ok() && !job_id.empty() && MayBeTransport(end.remote.error_code()) && !job_end &&
         reattaches < kMaxReattaches) {
    std::fprintf(stderr, "cloudgi: warning: the bake stream ended (%s); re-attaching to job %s\n",
                 end.remote.error_message().c_str(), job_id.c_str());
    std::this_thread::sleep_for(kReattachBackoff * (1 << reattaches));
    ++reattaches;
    collector.Interrupted();
    v1::WatchBakeRequest watch;
    watch.set_job_id(job_id);
    for (const auto& [id, hash] : collector.Known()) (*watch.mutable_known())[id] = hash;
    collector.CountRequest(watch);
    grpc::ClientContext ctx;
    std::unique_ptr<grpc::ClientReader<v1::BakeEvent>> reader = bakes_->WatchBake(&ctx, watch);
    const grpc::Status before = end.remote;
    end = ReadStream(ctx, *reader, collector, progress, job_id);
    job_end = end.events > 0 && !end.results && SameStatus(end.remote, before);
  }
  RETURN_IF_ERROR(end.local);
  RETURN_IF_ERROR(FromGrpc(end.remote, absl::StrCat("bake of scene '", request.scene_id(), "'")));
  RETURN_IF_ERROR(collector.CheckComplete());
  return reattaches;
}

absl::StatusOr<Lightmap> Client::ReadLightmap(const v1::LightmapReady& ready,
                                              LightmapCollector& collector) {
  grpc::ClientContext ctx;
  v1::ReadBlobRequest req;
  *req.mutable_digest() = ready.digest();
  collector.CountRequest(req);
  std::unique_ptr<grpc::ClientReader<v1::ReadBlobChunk>> reader = blobs_->ReadBlob(&ctx, req);
  std::string bytes;
  v1::ReadBlobChunk chunk;
  while (reader->Read(&chunk)) {
    collector.CountResponse(chunk);
    bytes += chunk.data();
  }
  const std::string what = absl::StrCat("ReadBlob of model '", ready.model_id(), "' lightmap");
  RETURN_IF_ERROR(FromGrpc(reader->Finish(), what));
  if (DigestOf(bytes) != FromProto(ready.digest())) {
    return absl::DataLossError(absl::StrCat(what, ": the bytes do not match the digest"));
  }
  return DecodeLightmap(bytes, ready.model_id());
}

absl::StatusOr<BakeResult> Client::Bake(const std::string& scene_id, const std::string& revision,
                                        const BakeSettings& settings, const ImportedScene& scene,
                                        const std::string& out_dir, const ProgressFn& progress) {
  OutputFolder out(scene, out_dir);
  v1::BakeRequest req;
  req.set_scene_id(scene_id);
  req.set_revision(revision);
  *req.mutable_settings() = ToProto(settings);
  // A folder that holds one revision's bake whole names that revision instead of listing every
  // lightmap (a few bytes instead of ~80 per model); a server without that bake (other settings,
  // another store) answers NOT_FOUND, and the list goes instead.
  req.set_known_revision(out.WholeRevision());
  // Proof that the folder holds that bake exactly: then unchanged notices need no digest.
  if (!req.known_revision().empty()) req.set_known_fingerprint(LightmapSetFingerprint(out.Known()));
  BakeResult result;
  std::optional<LightmapCollector> collector;
  for (;;) {
    collector.emplace(out.Models(), out.Known(), !req.known_revision().empty());
    absl::StatusOr<int> reattaches = StreamBake(req, *collector, progress, result.job_id);
    if (absl::IsNotFound(reattaches.status()) && !req.known_revision().empty()) {
      req.clear_known_revision();
      req.clear_known_fingerprint();
      continue;
    }
    RETURN_IF_ERROR(reattaches.status());
    result.reattaches = *reattaches;
    break;
  }
  const auto fetch = [&](const v1::LightmapReady& ready) {
    return ReadLightmap(ready, *collector);
  };
  RETURN_IF_ERROR(out.Write(scene_id, revision, *collector, fetch, result));
  result.request_bytes = collector->request_bytes();
  result.event_bytes = collector->event_bytes();
  result.event_bytes_by_kind = collector->event_bytes_by_kind();
  return result;
}

}  // namespace cloudgi
