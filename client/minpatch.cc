// `cloudgi minpatch`: resolve both revisions -> the bake of --from (digests only) -> the bake
// of --to holding those -> the patch folder.
#include "client/minpatch.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "client/client.h"
#include "client/file_names.h"
#include "client/output_files.h"
#include "client/sync_state.h"
#include "common/status_macros.h"
#include "server/service/convert.h"

namespace cloudgi {
namespace fs = std::filesystem;
namespace {

constexpr char kDeltaName[] = "manifest_delta.json";
constexpr char kSummaryName[] = "summary.json";

// One revision's bake as the patch needs it.
struct RevisionBake {
  std::map<std::string, std::string> digests;  // model id -> lightmap digest hash
  std::map<std::string, LightmapCollector::Received> lightmaps;
  v1::BakeStats stats;
  int64_t bytes_received = 0;
};

// --from / --to -> a revision: a digest as given, HEAD from GetScene, a tag from the state.
absl::StatusOr<std::string> Resolve(const std::string& flag, const std::string& value,
                                    const MinpatchCommand& cmd, const std::string& scene_id,
                                    Client& client) {
  if (IsRevisionDigest(value)) return value;
  if (value == "HEAD") {
    ASSIGN_OR_RETURN(const SceneRevision head, client.GetScene(scene_id, ""));
    return head.revision;
  }
  ASSIGN_OR_RETURN(const Tags tags, LoadTags(cmd.state_dir));
  auto it = tags.find(value);
  if (it == tags.end()) {
    return absl::NotFoundError(
        absl::StrCat(flag, ": unknown tag '", value, "' (not in ", TagsPath(cmd.state_dir), ")"));
  }
  return it->second;
}

// Bakes `revision` holding `known` plus the lightmaps of the bake of `from`, which the server
// then neither sends nor, for `from` itself, bakes (NOT_FOUND when it has no such bake).
absl::StatusOr<RevisionBake> BakeRevision(Client& client, const MinpatchCommand& cmd,
                                          const std::string& scene_id, const std::string& revision,
                                          const std::string& from, const SceneRevision& scene,
                                          std::map<std::string, std::string> known,
                                          const ProgressFn& progress) {
  v1::BakeRequest req;
  req.set_scene_id(scene_id);
  req.set_revision(revision);
  req.set_known_revision(from);
  *req.mutable_settings() = ToProto(cmd.settings);
  LightmapCollector collector(scene.ModelIds(), std::move(known), /*known_revision=*/true);
  std::string job_id;
  RETURN_IF_ERROR(client.StreamBake(req, collector, progress, job_id).status());
  RevisionBake bake;
  bake.stats = collector.done().stats();
  bake.bytes_received = collector.bytes_received();
  bake.lightmaps = collector.TakeReceived();
  for (const auto& [id, got] : bake.lightmaps) bake.digests[id] = got.ready.digest().hash();
  return bake;
}

nlohmann::json DeltaJson(const std::string& scene_id, const std::string& from,
                         const std::string& to, const PatchDelta& delta) {
  nlohmann::json added = nlohmann::json::array(), changed = nlohmann::json::array(),
                 removed = nlohmann::json::array();
  for (const auto& a : delta.added) {
    added.push_back({{"model_id", a.model_id}, {"file", a.file}, {"digest", a.digest}});
  }
  for (const auto& c : delta.changed) {
    changed.push_back({{"model_id", c.model_id},
                       {"file", c.file},
                       {"from_digest", c.from_digest},
                       {"to_digest", c.to_digest}});
  }
  for (const auto& r : delta.removed) {
    removed.push_back({{"model_id", r.model_id}, {"digest", r.digest}});
  }
  return {{"scene_id", scene_id}, {"from", from},       {"to", to},
          {"added", added},       {"changed", changed}, {"removed", removed}};
}

// PATH, made absolute and without a trailing '/', so it has a parent to write beside it in.
fs::path Normalized(const std::string& path) {
  fs::path p = fs::absolute(path).lexically_normal();
  return p.has_filename() ? p : p.parent_path();
}

// Swaps the finished `tmp` folder in for `dir` (an earlier patch, or nothing).
absl::Status RenameInto(const fs::path& tmp, const fs::path& dir) {
  std::error_code ec;
  const fs::path old =
      dir.parent_path() / absl::StrCat(".", dir.filename().string(), ".old-", getpid());
  const bool replace = fs::exists(dir);
  if (replace) fs::rename(dir, old, ec);
  if (!ec) fs::rename(tmp, dir, ec);
  if (ec)
    return absl::InternalError(absl::StrCat(dir.string(), ": cannot replace: ", ec.message()));
  if (replace) fs::remove_all(old, ec);
  return absl::OkStatus();
}

struct PatchInputs {
  std::string scene_id, from, to;
  PatchDelta delta;
  const RevisionBake* to_bake;
  int64_t bytes_downloaded;
  std::chrono::steady_clock::time_point start;
};

// Writes the patch into a fresh folder beside `dir`, then renames it into place.
absl::Status WritePatch(const fs::path& dir, const PatchInputs& in, const fs::path& tmp) {
  int64_t patch_bytes = 0;
  const auto write = [&](const std::string& rel, const std::string& bytes) {
    patch_bytes += static_cast<int64_t>(bytes.size());
    return WriteFileAtomically((tmp / rel).string(), bytes);
  };
  const auto write_lightmap = [&](const std::string& id, const std::string& file) -> absl::Status {
    auto it = in.to_bake->lightmaps.find(id);
    if (it == in.to_bake->lightmaps.end() || !it->second.lightmap) {
      return absl::DataLossError(absl::StrCat("the bake sent no lightmap for model '", id, "'"));
    }
    RETURN_IF_ERROR(WriteLightmapExrAtomically(*it->second.lightmap, (tmp / file).string()));
    patch_bytes += static_cast<int64_t>(fs::file_size(tmp / file));
    return absl::OkStatus();
  };
  for (const auto& a : in.delta.added) RETURN_IF_ERROR(write_lightmap(a.model_id, a.file));
  for (const auto& c : in.delta.changed) RETURN_IF_ERROR(write_lightmap(c.model_id, c.file));
  RETURN_IF_ERROR(
      write(kDeltaName, DeltaJson(in.scene_id, in.from, in.to, in.delta).dump(2) + "\n"));
  const nlohmann::json summary = {
      {"from", in.from},
      {"to", in.to},
      {"models_rebaked", in.to_bake->stats.models_rebaked()},
      {"models_reused", in.to_bake->stats.models_reused()},
      {"lightmaps_in_patch", in.delta.added.size() + in.delta.changed.size()},
      {"bytes_downloaded", in.bytes_downloaded},
      {"patch_bytes", patch_bytes},  // everything under PATCH but this file
      {"empty", in.delta.empty()},
      {"wall_seconds",
       std::chrono::duration<double>(std::chrono::steady_clock::now() - in.start).count()}};
  RETURN_IF_ERROR(write(kSummaryName, summary.dump(2) + "\n"));
  return RenameInto(tmp, dir);
}

// A folder that is neither missing, empty nor an earlier patch is not ours to replace.
absl::Status CheckReplaceable(const fs::path& dir) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) return absl::OkStatus();
  if (fs::is_directory(dir, ec) && (fs::is_empty(dir, ec) || fs::exists(dir / kDeltaName, ec))) {
    return absl::OkStatus();
  }
  return absl::FailedPreconditionError(absl::StrCat(dir.string(),
                                                    ": exists and is not a patch folder (no ",
                                                    kDeltaName, "); refusing to replace it"));
}

absl::StatusOr<PatchDelta> Run(const MinpatchCommand& cmd) {
  const auto start = std::chrono::steady_clock::now();
  const fs::path dir = Normalized(cmd.patch_dir);
  RETURN_IF_ERROR(CheckReplaceable(dir));
  std::string scene_id = cmd.scene_id;
  if (scene_id.empty()) {
    ASSIGN_OR_RETURN(const SyncState state, LoadSyncState(cmd.state_dir));
    if (state.scene_id.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("--state ", cmd.state_dir,
                       ": no scene synced there (no .cloudgi/state.json); pass "
                       "--scene-id"));
    }
    scene_id = state.scene_id;
  }
  ASSIGN_OR_RETURN(Connection conn, Connect(cmd));
  Client client(conn.channel, conn.identity);
  PatchInputs in{scene_id};
  ASSIGN_OR_RETURN(in.from, Resolve("--from", cmd.from, cmd, scene_id, client));
  ASSIGN_OR_RETURN(in.to, Resolve("--to", cmd.to, cmd, scene_id, client));
  ASSIGN_OR_RETURN(const SceneRevision from_scene, client.GetScene(scene_id, in.from));
  ASSIGN_OR_RETURN(const SceneRevision to_scene, client.GetScene(scene_id, in.to));
  // Digests only: through known_revision the client holds every lightmap of the from bake.
  ASSIGN_OR_RETURN(RevisionBake from_bake,
                   BakeRevision(client, cmd, scene_id, in.from, in.from, from_scene, {}, nullptr));
  ProgressPrinter printer = StdoutProgress();
  absl::StatusOr<RevisionBake> to_bake =
      BakeRevision(client, cmd, scene_id, in.to, in.from, to_scene, from_bake.digests,
                   [&](const ProgressUpdate& p) { printer.Update(p); });
  printer.Finish();
  RETURN_IF_ERROR(to_bake.status());
  in.delta = DiffBakes(from_bake.digests, to_bake->digests);
  in.to_bake = &*to_bake;
  in.bytes_downloaded = from_bake.bytes_received + to_bake->bytes_received;
  in.start = start;
  const fs::path tmp =
      dir.parent_path() / absl::StrCat(".", dir.filename().string(), ".tmp-", getpid());
  std::error_code ec;
  fs::remove_all(tmp, ec);
  absl::Status written = WritePatch(dir, in, tmp);
  fs::remove_all(tmp, ec);  // left only when writing failed
  RETURN_IF_ERROR(written);
  std::printf("cloudgi: patch %s -> %s: %zu added, %zu changed, %zu removed; %s\n",
              in.from.substr(0, 12).c_str(), in.to.substr(0, 12).c_str(), in.delta.added.size(),
              in.delta.changed.size(), in.delta.removed.size(), dir.string().c_str());
  return in.delta;
}

}  // namespace

PatchDelta DiffBakes(const std::map<std::string, std::string>& from,
                     const std::map<std::string, std::string>& to) {
  std::vector<std::string> ids;
  for (const auto& [id, digest] : to) ids.push_back(id);
  const std::map<std::string, std::string> stems = AssignFileStems(ids);
  PatchDelta delta;
  for (const auto& [id, digest] : to) {
    const std::string file = LightmapFile(stems.at(id));
    auto it = from.find(id);
    if (it == from.end()) {
      delta.added.push_back({id, file, digest});
    } else if (it->second != digest) {
      delta.changed.push_back({id, file, it->second, digest});
    }
  }
  for (const auto& [id, digest] : from) {
    if (to.count(id) == 0) delta.removed.push_back({id, digest});
  }
  return delta;
}

int RunMinpatch(const MinpatchCommand& cmd) {
  const absl::StatusOr<PatchDelta> delta = Run(cmd);
  if (!delta.ok()) return ReportFailure(delta.status());
  return cmd.detailed_exitcode && !delta->empty() ? kExitPatchNotEmpty : kExitOk;
}

}  // namespace cloudgi
