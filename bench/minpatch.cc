// bench_minpatch: issue 6's benchmark. A 100-model level is synced and baked through the client
// library and an embedded server (the path `cloudgi bake` takes without --server: bakes run in
// a cloudgi-worker child, the action cache and the incremental base lookup are the real ones);
// then one crate moves and the edited revision is baked again. One JSON document on stdout,
// progress on stderr.
//
//   bench_minpatch [--quick]
// --quick: a 24-model level at 2 texels/m, no super-sampling, 1 bounce: a smoke run of a few
// seconds.
//
// Steps, each on the same server and store (a fresh temporary one per run):
//   full         Sync + Bake of revision R into OUT (an empty folder): everything baked.
//   incremental  crate/07 moved by (1.5, 0, 1) m, Sync + Bake of R+1 into OUT: incremental by
//                default (the server's base is R's bake), OUT's lightmaps are `known`.
//   repeat       Bake of R+1 into OUT again: the action cache answers, nothing is written.
//   exact        Bake of R+1 with settings.exact into an empty folder: the accuracy reference.
// Times are wall seconds (steady_clock) around Client::Sync and Client::Bake (the bake stream
// until Done, the lightmaps' verification, the EXRs and the manifest written).
//
// Bytes are measured on the client, as the summed protobuf sizes (ByteSizeLong) of the messages
// a step sent (bytes_up: GetScene, FindMissingBlobs, WriteBlob chunks with their data,
// ScenePatch, BakeRequest, WatchBakeRequest) and received (bytes_down: every response and every
// BakeEvent), without gRPC's framing (SyncResult / BakeResult in client/client.h).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <glm/gtc/matrix_transform.hpp>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "bench/child_runner.h"
#include "bench/city_scene.h"
#include "bench/temp_dir.h"
#include "client/client.h"
#include "common/gltf_import.h"
#include "common/lightmap.h"
#include "common/mesh_blob.h"
#include "common/status_macros.h"
#include "server/service/convert.h"
#include "server/service/embedded.h"

namespace cloudgi {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

// Issue 6's aims.
constexpr double kMaxIncrementalOverFull = 0.10;   // incremental bake_s / full bake_s
constexpr double kMaxBytesDownOverChanged = 1.05;  // bytes down / the changed lightmaps' bytes
constexpr int64_t kBytesUpPerModel = 100;  // bytes up allowed per model, over the change itself

constexpr char kSceneId[] = "minpatch_bench";
constexpr char kMovedModel[] = "crate/07";
const glm::vec3 kMove(1.5f, 0.0f, 1.0f);               // metres, world space
const glm::vec3 kSkyRadiance(300.0f, 350.0f, 420.0f);  // cd/m^2

constexpr char kUsage[] = "usage: bench_minpatch [--quick]";

struct Flags {
  bool quick = false;
};

// The level and the bake settings of a run.
struct Config {
  CityOptions city;
  int bounces = 2;
};

Config ConfigFor(const Flags& f) {
  Config c;
  CityOptions& o = c.city;
  if (f.quick) {
    // 24 models on a 36 m level, still with eight crates so that crate/07 exists.
    o.tiles_per_side = 3;
    o.point_lights = 4;
    o.buildings = 3;
    o.crates = 8;
    o.walls = 2;
    o.poles = 2;
    o.texel_density = 2.0f;
    o.supersample = 1;
    c.bounces = 1;
  } else {
    // 36 + 16 + 30 + 10 + 8 = 100 models on a 72 m level.
    o.tiles_per_side = 6;
    o.point_lights = 12;
    o.buildings = 16;
    o.crates = 30;
    o.walls = 10;
    o.poles = 8;
    o.texel_density = 4.0f;
    o.supersample = 2;
    c.bounces = 2;
  }
  return c;
}

bool ParseFlags(int argc, char** argv, Flags* f, std::string* error) {
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--quick") {
      f->quick = true;
    } else {
      *error = "unknown flag '" + arg + "'; " + kUsage;
      return false;
    }
  }
  return true;
}

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// The level as the client holds an imported glTF: the scene, every mesh blob (EncodeMesh) by
// digest hash, and the decoded meshes.
absl::StatusOr<ImportedScene> ToImported(const BakeInput& in) {
  ImportedScene s;
  s.scene = in.scene;
  s.meshes = in.meshes;
  for (const auto& [hash, mesh] : in.meshes) {
    std::string bytes = EncodeMesh(mesh);
    if (DigestOf(bytes).hash != hash) {
      return absl::InternalError(absl::StrCat("mesh ", hash, " encodes to another digest"));
    }
    s.blobs[hash] = std::move(bytes);
  }
  for (const auto& [id, model] : s.scene.models) {
    auto it = s.blobs.find(model.mesh.hash);
    if (it == s.blobs.end() || static_cast<int64_t>(it->second.size()) != model.mesh.size) {
      return absl::InternalError(absl::StrCat("model '", id, "': mesh digest ",
                                              model.mesh.ToString(), " matches no mesh blob"));
    }
  }
  return s;
}

// Serialized bytes of the entities of `after` that are new or differ from `before`'s (what a
// sync of `after` on top of `before` upserts).
int64_t ChangedEntityBytes(const Scene& before, const Scene& after, int* count) {
  std::map<std::string, std::string> old;  // entity key -> digest
  for (const v1::Entity& e : SceneToEntities(before)) old[EntityKey(RefOf(e))] = EntityDigest(e);
  int64_t bytes = 0;
  *count = 0;
  for (const v1::Entity& e : SceneToEntities(after)) {
    auto it = old.find(EntityKey(RefOf(e)));
    if (it != old.end() && it->second == EntityDigest(e)) continue;
    bytes += static_cast<int64_t>(e.ByteSizeLong());
    *count += 1;
  }
  return bytes;
}

// Mean |a - b| over texels and channels, relative to b's mean: the reuse threshold's metric
// (a relative change of the model's irradiance), as in tests/bake/incremental_gpu_test.cc.
double MeanRelative(const Lightmap& a, const Lightmap& b) {
  double diff = 0, sum = 0;
  for (size_t i = 0; i < b.texels.size() && i < a.texels.size(); ++i) {
    diff += std::abs(HalfToFloat(a.texels[i]) - HalfToFloat(b.texels[i]));
    sum += HalfToFloat(b.texels[i]);
  }
  return sum > 0 ? diff / sum : (diff > 0 ? 1.0 : 0.0);
}

std::map<std::string, const ManifestEntry*> ByModel(const Manifest& m) {
  std::map<std::string, const ManifestEntry*> out;
  for (const ManifestEntry& e : m.models) out[e.model_id] = &e;
  return out;
}

// One step's sync (optional) and bake, timed, with the wire bytes both moved.
struct Step {
  bool synced = false;
  double sync_s = 0, bake_s = 0;
  SyncResult sync;
  BakeResult bake;
  // Client-observed wall seconds per progress stage: from a stage's first event to the next
  // stage's (the last to the end of Client::Bake), summed over the stage's runs; "start" is
  // from the request to the first event.
  std::map<std::string, double> stage_s;

  int64_t BytesUp() const { return sync.request_bytes + bake.request_bytes; }
  int64_t BytesDown() const { return sync.response_bytes + bake.event_bytes; }
};

class Runner {
 public:
  Runner(std::shared_ptr<grpc::Channel> channel, std::string identity)
      : client_(std::move(channel), std::move(identity)) {}

  absl::StatusOr<Step> Run(const std::string& name, const ImportedScene& scene,
                           const std::string* revision, const BakeSettings& settings,
                           const std::string& out_dir) {
    Step step;
    std::fprintf(stderr, "bench_minpatch: %s ...\n", name.c_str());
    const Clock::time_point t0 = Clock::now();
    if (revision == nullptr) {
      ASSIGN_OR_RETURN(step.sync, client_.Sync(kSceneId, scene, out_dir));
      step.synced = true;
    }
    const Clock::time_point t1 = Clock::now();
    const std::string rev = revision != nullptr ? *revision : step.sync.revision;
    std::vector<std::pair<std::string, Clock::time_point>> stages = {{"start", t1}};
    ASSIGN_OR_RETURN(step.bake,
                     client_.Bake(kSceneId, rev, settings, scene, out_dir,
                                  [&](const ProgressUpdate& p) { OnProgress(p, stages); }));
    const Clock::time_point t2 = Clock::now();
    step.sync_s = Seconds(t0, t1);
    step.bake_s = Seconds(t1, t2);
    for (size_t k = 0; k < stages.size(); ++k) {
      const Clock::time_point end = k + 1 < stages.size() ? stages[k + 1].second : t2;
      step.stage_s[stages[k].first] += Seconds(stages[k].second, end);
    }
    const v1::BakeStats& st = step.bake.stats;
    if (!st.device().empty()) device_ = st.device();
    const std::string sync = step.synced ? absl::StrFormat("sync %.2f s, ", step.sync_s) : "";
    std::fprintf(stderr,
                 "bench_minpatch:   %s: %sbake %.2f s%s; %d re-baked, %d reused; "
                 "%d files written; %lld B up, %lld B down\n",
                 name.c_str(), sync.c_str(), step.bake_s, st.cached() ? " (cached)" : "",
                 st.models_rebaked(), st.models_reused(), step.bake.files_written,
                 static_cast<long long>(step.BytesUp()), static_cast<long long>(step.BytesDown()));
    return step;
  }

  const std::string& vulkan_device() const { return device_; }

 private:
  // Each change of stage, timed and on one stderr line (not one per model).
  void OnProgress(const ProgressUpdate& p,
                  std::vector<std::pair<std::string, Clock::time_point>>& stages) {
    if (p.stage == stages.back().first) return;
    stages.emplace_back(p.stage, Clock::now());
    std::fprintf(stderr, "bench_minpatch:     [%3d%%] %s\n", static_cast<int>(p.fraction * 100),
                 p.stage.c_str());
  }

  Client client_;
  std::string device_;  // the Vulkan device the worker baked on (BakeStats.device)
};

json StepJson(const Step& s) {
  json j{{"bake_s", s.bake_s},
         {"server_bake_s", s.bake.stats.wall_seconds()},
         {"bytes_up", s.BytesUp()},
         {"bytes_down", s.BytesDown()},
         {"lightmaps_sent", s.bake.stats.lightmaps_sent()},
         {"lightmaps_unchanged", s.bake.stats.lightmaps_unchanged()},
         {"cached", s.bake.stats.cached()},
         {"worker_job", s.bake.stats.worker_job()},
         {"warm_device", s.bake.stats.warm_device()},
         {"files_written", s.bake.files_written},
         {"event_bytes_by_kind", s.bake.event_bytes_by_kind},
         {"stage_s", s.stage_s}};
  if (s.synced) {
    j["sync_s"] = s.sync_s;
    j["wall_s"] = s.sync_s + s.bake_s;
    j["entities_sent"] = s.sync.upserts;
    j["blobs_uploaded"] = s.sync.blobs_uploaded;
    j["blob_bytes_uploaded"] = s.sync.bytes_uploaded;
    json up = s.sync.request_bytes_by_message;
    up["BakeRequest"] = s.bake.request_bytes;  // with any WatchBakeRequest of a re-attach
    j["bytes_up_by_message"] = std::move(up);
  }
  return j;
}

absl::Status RunBenchmark(const Flags& f, json& doc) {
  const Config cfg = ConfigFor(f);
  ASSIGN_OR_RETURN(BakeInput input, MakeCityScene(cfg.city));
  input.settings.bounces = cfg.bounces;
  input.scene.environment.sky_radiance = kSkyRadiance;
  const BakeSettings settings = input.settings;
  doc["settings"] = {{"scene", "bench/city_scene MakeCityScene, default seed"},
                     {"tiles_per_side", cfg.city.tiles_per_side},
                     {"tile_size_m", cfg.city.tile_size},
                     {"point_lights", cfg.city.point_lights},
                     {"buildings", cfg.city.buildings},
                     {"crates", cfg.city.crates},
                     {"walls", cfg.city.walls},
                     {"poles", cfg.city.poles},
                     {"texel_density", settings.texel_density},
                     {"supersample", settings.supersample},
                     {"bounces", settings.bounces},
                     {"sky_radiance", {kSkyRadiance.x, kSkyRadiance.y, kSkyRadiance.z}},
                     {"reuse_threshold", settings.reuse_threshold},
                     {"moved_model", kMovedModel},
                     {"move_m", {kMove.x, kMove.y, kMove.z}},
                     {"quick", f.quick}};
  doc["scene"] = {{"models", input.scene.models.size()},
                  {"texels", CityTexels(input)},
                  {"lights", input.scene.lights.size()}};
  ASSIGN_OR_RETURN(const ImportedScene r0, ToImported(input));
  ImportedScene r1 = r0;
  auto moved = r1.scene.models.find(kMovedModel);
  if (moved == r1.scene.models.end()) {
    return absl::InvalidArgumentError(absl::StrCat("the level has no model '", kMovedModel, "'"));
  }
  moved->second.world = glm::translate(glm::mat4(1.0f), kMove) * moved->second.world;

  ASSIGN_OR_RETURN(const bench::TempDir tmp, bench::TempDir::Make("bench_minpatch"));
  const std::string store = tmp.Sub("store"), out = tmp.Sub("out"), exact_out = tmp.Sub("exact");
  for (const std::string& dir : {store, out, exact_out}) fs::create_directories(dir);
  ASSIGN_OR_RETURN(
      std::unique_ptr<EmbeddedServer> server,
      EmbeddedServer::Start(ServerOptions{.store_dir = store, .worker_path = CLOUDGI_WORKER_PATH}));
  Runner runner(server->Channel(), absl::StrCat("embedded:", store));
  // A running daemon's waiting worker has its device open and warm (server/service/job_runner.h):
  // give this one the time it takes (~0.4 s) so that every step bakes as a running daemon does.
  std::this_thread::sleep_for(std::chrono::seconds(2));

  ASSIGN_OR_RETURN(const Step full, runner.Run("full bake of R", r0, nullptr, settings, out));
  ASSIGN_OR_RETURN(const Step inc,
                   runner.Run(absl::StrCat("incremental bake of R+1 (", kMovedModel, " moved)"), r1,
                              nullptr, settings, out));
  const std::string r1_rev = inc.sync.revision;
  ASSIGN_OR_RETURN(const Step repeat, runner.Run("repeat bake of R+1", r1, &r1_rev, settings, out));
  BakeSettings exact_settings = settings;
  exact_settings.exact = true;
  ASSIGN_OR_RETURN(const Step exact,
                   runner.Run("exact bake of R+1", r1, &r1_rev, exact_settings, exact_out));
  doc["machine"]["vulkan_device"] = runner.vulkan_device();

  // The lightmaps that R+1 changed: their digests differ between the two bakes.
  const auto before = ByModel(full.bake.manifest), after = ByModel(inc.bake.manifest);
  int changed = 0;
  int64_t changed_bytes = 0;
  for (const auto& [id, entry] : after) {
    auto it = before.find(id);
    if (it != before.end() && it->second->digest == entry->digest) continue;
    changed += 1;
    changed_bytes += static_cast<int64_t>(EncodeLightmap(inc.bake.lightmaps.at(id)).size());
  }
  int entities_changed = 0;
  const int64_t entity_bytes = ChangedEntityBytes(r0.scene, r1.scene, &entities_changed);

  // Accuracy: the incremental bake against the exact one, per model.
  double worst = 0, worst_reused = 0, max_bound = 0;
  std::string worst_model, worst_reused_model;
  int reused = 0;
  for (const auto& [id, entry] : after) {
    const double rel = MeanRelative(inc.bake.lightmaps.at(id), exact.bake.lightmaps.at(id));
    if (rel >= worst) {
      worst = rel;
      worst_model = id;
    }
    if (entry->reused_from.empty()) continue;
    reused += 1;
    max_bound = std::max(max_bound, entry->reuse_bound);
    if (rel >= worst_reused) {
      worst_reused = rel;
      worst_reused_model = id;
    }
  }

  const int models = static_cast<int>(r1.scene.models.size());
  doc["full"] = StepJson(full);
  json i = StepJson(inc);
  i["models_rebaked"] = inc.bake.stats.models_rebaked();
  i["models_reused"] = inc.bake.stats.models_reused();
  i["base_revision_is_r"] = inc.bake.stats.base_revision() == full.sync.revision;
  i["reused_in_manifest"] = reused;
  i["max_reuse_bound"] = max_bound;
  i["changed_lightmaps"] = changed;
  i["changed_lightmap_bytes"] = changed_bytes;
  i["changed_entities"] = entities_changed;
  i["changed_entity_bytes"] = entity_bytes;
  doc["incremental"] = std::move(i);
  doc["repeat"] = {{"bake_s", repeat.bake_s},
                   {"cached", repeat.bake.stats.cached()},
                   {"bytes_up", repeat.BytesUp()},
                   {"bytes_down", repeat.BytesDown()},
                   {"files_written", repeat.bake.files_written}};
  doc["exact"] = {{"bake_s", exact.bake_s},
                  {"cached", exact.bake.stats.cached()},
                  {"models_rebaked", exact.bake.stats.models_rebaked()},
                  {"max_mean_relative_vs_incremental", worst},
                  {"worst_model", worst_model},
                  {"max_mean_relative_reused", reused > 0 ? json(worst_reused) : json(nullptr)},
                  {"worst_reused_model", worst_reused_model}};

  // "Changed entities and blobs": the upserted entities plus the blob bytes uploaded (none for
  // a move: no mesh changes), plus the per-model allowance for digests, ids and the request.
  const int64_t allowance = entity_bytes + inc.sync.bytes_uploaded + kBytesUpPerModel * models;
  doc["aims"] = {{"incremental_over_full_max", kMaxIncrementalOverFull},
                 {"bytes_down_over_changed_max", kMaxBytesDownOverChanged},
                 {"bytes_up_per_model", kBytesUpPerModel},
                 {"bytes_up_allowance", allowance}};
  const double bake_ratio = full.bake_s > 0 ? inc.bake_s / full.bake_s : 0.0;
  const double wall_ratio =
      full.sync_s + full.bake_s > 0 ? (inc.sync_s + inc.bake_s) / (full.sync_s + full.bake_s) : 0;
  const double down_ratio =
      changed_bytes > 0 ? static_cast<double>(inc.BytesDown()) / changed_bytes : 0.0;
  const double up_ratio = static_cast<double>(inc.BytesUp()) / static_cast<double>(allowance);
  doc["summary"] = {
      {"incremental_over_full", {{"bake_s", bake_ratio}, {"wall_s", wall_ratio}}},
      {"bytes_down_over_changed", changed_bytes > 0 ? json(down_ratio) : json(nullptr)},
      {"bytes_up_over_allowance", up_ratio},
      {"time_aim_met", bake_ratio <= kMaxIncrementalOverFull},
      {"bytes_down_aim_met", changed_bytes > 0 && down_ratio <= kMaxBytesDownOverChanged},
      {"bytes_up_aim_met", up_ratio <= 1.0},
      {"repeat_cached_nothing_written",
       repeat.bake.stats.cached() && repeat.bake.files_written == 0}};
  return absl::OkStatus();
}

int Main(int argc, char** argv) {
  Flags f;
  std::string error;
  if (!ParseFlags(argc, argv, &f, &error)) {
    std::fprintf(stderr, "bench_minpatch: %s\n", error.c_str());
    return 2;
  }
  json doc = bench::DocumentHead("minpatch", CLOUDGI_BAKER_VERSION, "bench_minpatch", argc, argv);
  const Clock::time_point start = Clock::now();
  const absl::Status st = RunBenchmark(f, doc);
  doc["total_s"] = Seconds(start, Clock::now());
  if (!st.ok()) {
    doc["error"] = st.ToString();
    std::fprintf(stderr, "bench_minpatch: %s\n", st.ToString().c_str());
  }
  std::printf("%s\n", doc.dump(2).c_str());
  return st.ok() ? 0 : 1;
}

}  // namespace
}  // namespace cloudgi

int main(int argc, char** argv) { return cloudgi::Main(argc, argv); }
