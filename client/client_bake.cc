// Client::Bake: one StartBake stream -> verified lightmaps -> EXR files + lightmaps.json.
#include <algorithm>
#include <filesystem>
#include <optional>
#include <set>

#include "absl/strings/str_cat.h"
#include "client/client.h"
#include "client/file_names.h"
#include "common/status_macros.h"
#include "server/service/convert.h"

namespace cloudgi {
namespace fs = std::filesystem;
namespace {

constexpr char kLightmapDir[] = "lightmaps";

// Collects one model's bake results from the event stream and writes its files.
class BakeReceiver {
 public:
  BakeReceiver(const ImportedScene& scene, const std::string& out_dir)
      : out_dir_(out_dir), old_(ReadManifest(out_dir)) {
    if (old_.ok()) existing_ = VerifiedLightmaps(out_dir, *old_);
    std::vector<std::string> ids;
    for (const auto& [id, model] : scene.scene.models) ids.push_back(id);
    stems_ = AssignFileStems(ids);
  }

  std::map<std::string, std::string> Known() const {
    std::map<std::string, std::string> known;
    for (const auto& [id, e] : existing_) known[id] = e.digest.hash;
    return known;
  }

  absl::Status OnReady(const v1::LightmapReady& ready);
  absl::Status OnChunk(const v1::LightmapChunk& chunk);
  void OnWarning(const v1::Warning& w) { warnings_.insert({w.entity_id(), w.message()}); }
  // Checks every model arrived, writes the manifest and removes files of models now gone.
  absl::StatusOr<BakeResult> Finish(const std::string& scene_id, const std::string& revision,
                                    const v1::BakeStats& stats);

 private:
  absl::Status Store(const std::string& model_id, Lightmap lm, const Digest& digest);

  std::string out_dir_;
  absl::StatusOr<Manifest> old_;
  std::map<std::string, ExistingLightmap> existing_;
  std::map<std::string, std::string> stems_;
  std::optional<v1::LightmapReady> pending_;  // the lightmap whose chunks are arriving
  std::string bytes_;
  std::set<std::pair<std::string, std::string>> warnings_;
  BakeResult result_;
};

absl::Status BakeReceiver::OnReady(const v1::LightmapReady& ready) {
  const std::string& id = ready.model_id();
  if (pending_) {
    return absl::DataLossError(absl::StrCat("lightmap for model '", pending_->model_id(),
                                            "' ended before its last chunk"));
  }
  if (stems_.count(id) == 0) {
    return absl::DataLossError(absl::StrCat("server sent a lightmap for unknown model '", id, "'"));
  }
  const Digest digest = FromProto(ready.digest());
  if (ready.unchanged()) {
    auto it = existing_.find(id);
    if (it == existing_.end() || it->second.digest != digest) {
      return absl::DataLossError(
          absl::StrCat("server reported model '", id, "' unchanged, but its digest is not ours"));
    }
    return Store(id, it->second.lightmap, digest);
  }
  if (ready.encoding() != v1::LIGHTMAP_ENCODING_RGB_HALF) {
    return absl::DataLossError(absl::StrCat("lightmap for model '", id, "': unknown encoding ",
                                            static_cast<int>(ready.encoding())));
  }
  pending_ = ready;
  bytes_.clear();
  return absl::OkStatus();
}

absl::Status BakeReceiver::OnChunk(const v1::LightmapChunk& chunk) {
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
  return Store(id, std::move(lm), digest);
}

absl::Status BakeReceiver::Store(const std::string& model_id, Lightmap lm, const Digest& digest) {
  const std::string file = absl::StrCat(kLightmapDir, "/", stems_.at(model_id), ".exr");
  auto it = existing_.find(model_id);
  const bool same = it != existing_.end() && it->second.file == file &&
                    it->second.digest == digest && fs::exists(fs::path(out_dir_) / file);
  if (same) {
    result_.files_kept += 1;
  } else {
    RETURN_IF_ERROR(WriteLightmapExrAtomically(lm, (fs::path(out_dir_) / file).string()));
    result_.files_written += 1;
  }
  result_.manifest.models.push_back({model_id, file, lm.width, lm.height, digest.hash});
  lm.model_id = model_id;
  result_.lightmaps[model_id] = std::move(lm);
  return absl::OkStatus();
}

absl::StatusOr<BakeResult> BakeReceiver::Finish(const std::string& scene_id,
                                                const std::string& revision,
                                                const v1::BakeStats& stats) {
  if (pending_) {
    return absl::DataLossError(absl::StrCat("lightmap for model '", pending_->model_id(),
                                            "' ended before its last chunk"));
  }
  for (const auto& [id, stem] : stems_) {
    if (result_.lightmaps.count(id) == 0) {
      return absl::DataLossError(
          absl::StrCat("the bake returned no lightmap for model '", id, "'"));
    }
  }
  std::sort(result_.manifest.models.begin(), result_.manifest.models.end(),
            [](const ManifestEntry& a, const ManifestEntry& b) { return a.model_id < b.model_id; });
  result_.manifest.scene_id = scene_id;
  result_.manifest.revision = revision;
  for (const auto& [entity, message] : warnings_) {
    result_.manifest.warnings.push_back({entity, message});
  }
  RETURN_IF_ERROR(WriteManifest(out_dir_, result_.manifest));
  // Remove lightmaps of models that left the scene (only files our own manifest listed).
  std::set<std::string> current;
  for (const ManifestEntry& e : result_.manifest.models) current.insert(e.file);
  if (old_.ok()) {
    for (const ManifestEntry& e : old_->models) {
      const bool ours = e.file.rfind(absl::StrCat(kLightmapDir, "/"), 0) == 0 &&
                        e.file.find("..") == std::string::npos;
      std::error_code ec;
      if (ours && current.count(e.file) == 0) fs::remove(fs::path(out_dir_) / e.file, ec);
    }
  }
  result_.stats = stats;
  return std::move(result_);
}

ProgressUpdate ToUpdate(const v1::Progress& p) {
  return {p.fraction(), p.stage(), p.message(), p.eta_seconds(), p.tiles_done(), p.tiles_total()};
}

}  // namespace

absl::StatusOr<BakeResult> Client::Bake(const std::string& scene_id, const std::string& revision,
                                        const BakeSettings& settings, const ImportedScene& scene,
                                        const std::string& out_dir, const ProgressFn& progress) {
  BakeReceiver receiver(scene, out_dir);
  v1::BakeRequest req;
  req.set_scene_id(scene_id);
  req.set_revision(revision);
  *req.mutable_settings() = ToProto(settings);
  for (const auto& [id, hash] : receiver.Known()) (*req.mutable_known())[id] = hash;

  grpc::ClientContext ctx;  // no deadline: a bake takes as long as it takes
  std::unique_ptr<grpc::ClientReader<v1::BakeEvent>> reader = bakes_->StartBake(&ctx, req);
  v1::BakeEvent event;
  std::optional<v1::Done> done;
  absl::Status failed;
  while (failed.ok() && reader->Read(&event)) {
    switch (event.event_case()) {
      case v1::BakeEvent::kProgress:
        if (progress) progress(ToUpdate(event.progress()));
        break;
      case v1::BakeEvent::kLightmap:
        failed = receiver.OnReady(event.lightmap());
        break;
      case v1::BakeEvent::kChunk:
        failed = receiver.OnChunk(event.chunk());
        break;
      case v1::BakeEvent::kWarning:
        receiver.OnWarning(event.warning());
        break;
      case v1::BakeEvent::kDone:
        done = event.done();
        for (const v1::Warning& w : done->warnings()) receiver.OnWarning(w);
        break;
      case v1::BakeEvent::EVENT_NOT_SET:
        break;
    }
  }
  if (!failed.ok()) {
    ctx.TryCancel();  // stop the stream; Finish() then reports CANCELLED, which we ignore
    const grpc::Status cancelled = reader->Finish();
    (void)cancelled;
    return failed;
  }
  RETURN_IF_ERROR(FromGrpc(reader->Finish(), absl::StrCat("bake of scene '", scene_id, "'")));
  if (!done) return absl::DataLossError("the bake stream ended without a Done event");
  return receiver.Finish(scene_id, revision, done->stats());
}

}  // namespace cloudgi
