// Integration tests of BakeService over real gRPC on 127.0.0.1:0: worker crashes, worker
// errors, cancellation (with small shell-script workers), and a real cloudgi-worker bake.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>

#include <chrono>
#include <fstream>
#include <glm/gtc/matrix_transform.hpp>
#include <map>
#include <optional>
#include <thread>

#include "absl/strings/match.h"
#include "cloudgi/v1/bake.grpc.pb.h"
#include "common/digest.h"
#include "common/lightmap.h"
#include "tests/service/service_test_util.h"

namespace cloudgi {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

struct BakeRun {
  grpc::Status status;
  std::vector<v1::BakeEvent> events;
  std::map<std::string, v1::LightmapReady> ready;
  std::map<std::string, std::string> bytes;  // model id -> reassembled chunks
  int chunks = 0;
  std::optional<v1::Done> done;
};

// `from_start`: the reader has read nothing yet, so its first event must name the job.
BakeRun Collect(grpc::ClientReader<v1::BakeEvent>* reader, bool from_start = true) {
  BakeRun run;
  v1::BakeEvent ev;
  while (reader->Read(&ev)) {
    EXPECT_EQ(ev.job_id().empty(), !from_start || !run.events.empty())
        << "the first event names its job, the others leave it out";
    if (ev.has_lightmap()) run.ready[ev.lightmap().model_id()] = ev.lightmap();
    if (ev.has_chunk()) {
      std::string& b = run.bytes[ev.chunk().model_id()];
      EXPECT_EQ(ev.chunk().offset(), static_cast<int64_t>(b.size()));
      EXPECT_LE(ev.chunk().data().size(), 1u << 20);
      b += ev.chunk().data();
      ++run.chunks;
    }
    if (ev.has_done()) run.done = ev.done();
    run.events.push_back(ev);
  }
  run.status = reader->Finish();
  return run;
}

class BakeServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("cloudgi_bake_service_test");
    options_.store_dir = (dir_ / "store").string();
    options_.worker_path = CLOUDGI_WORKER_PATH;
  }
  void TearDown() override {
    server_.reset();
    std::filesystem::remove_all(dir_);
  }
  // A worker stand-in: a shell script that appends a line to <dir>/<log> when started, then
  // runs `body`. `serving`: it speaks cloudgi-worker --serve's protocol (reads its jobs from
  // stdin), else the one-job protocol.
  void UseScript(const char* log, const std::string& body, bool serving) {
    const std::string path = (dir_ / "worker.sh").string();
    std::ofstream(path) << "#!/bin/sh\necho x >> " << (dir_ / log).string() << "\n" << body << "\n";
    ::chmod(path.c_str(), 0755);
    options_.worker_path = path;
    options_.serving_workers = serving;
  }
  void UseScriptWorker(const std::string& body) { UseScript("attempts", body, false); }
  void UseServingScript(const std::string& body) { UseScript("spawns", body, true); }
  int Lines(const char* name) const {
    std::ifstream in(dir_ / name);
    int n = 0;
    for (std::string line; std::getline(in, line);) ++n;
    return n;
  }
  int Attempts() const {
    std::ifstream in(dir_ / "attempts");
    int n = 0;
    for (std::string line; std::getline(in, line);) ++n;
    return n;
  }
  // Starts the server and syncs the one-quad scene; returns its revision.
  std::string StartWithQuad(glm::vec3 light_pos = glm::vec3(0, 1, 0)) {
    server_ = testing::TestServer::Start(options_);
    blobs_ = v1::BlobService::NewStub(server_->channel());
    bake_ = v1::BakeService::NewStub(server_->channel());
    auto scenes = v1::SceneService::NewStub(server_->channel());
    const std::string mesh = EncodeMesh(testing::QuadMesh());
    EXPECT_TRUE(testing::UploadBlob(*blobs_, mesh).ok());
    grpc::ClientContext ctx;
    v1::ApplyPatchResponse resp;
    const grpc::Status st = scenes->ApplyPatch(
        &ctx, testing::FullPatch("room", "", testing::QuadScene(DigestOf(mesh), light_pos, kI)),
        &resp);
    EXPECT_TRUE(st.ok()) << st.error_message();
    return resp.revision();
  }
  v1::BakeRequest Request(const std::string& revision) {
    v1::BakeRequest req;
    req.set_scene_id("room");
    req.set_revision(revision);
    req.mutable_settings()->set_resolution(16);
    return req;
  }
  // Starts a fresh server on an empty store, bakes two quads that share the edge x = 1, each
  // under its own lamp, neither reaching the other, then moves "FarBulb" and bakes again.
  // Returns the lightmap bytes ("Quad0", "Far0" of the first bake, "Far1" of the second) and
  // the second bake's stats.
  std::map<std::string, std::string> BakeTwoQuadsAndMoveFarBulb(v1::BakeStats* second_stats) {
    server_.reset();
    std::filesystem::remove_all(options_.store_dir);
    Scene scene = StartWithTwoQuads(2.0f, 1.2f);
    const std::string r0 = Apply(testing::FullPatch("room", "", scene));
    BakeRun first = Bake(Request(r0));
    EXPECT_TRUE(first.status.ok()) << first.status.error_message();
    scene.lights["FarBulb"].position = glm::vec3(2.2f, 1, 0);
    BakeRun second = Bake(Request(Apply(LightPatch(r0, scene, "FarBulb"))));
    EXPECT_TRUE(second.status.ok()) << second.status.error_message();
    if (second.done) *second_stats = second.done->stats();
    EXPECT_TRUE(second.ready["Quad"].reused());
    return {{"Quad0", first.bytes["Quad"]},
            {"Far0", first.bytes["Far"]},
            {"Far1", second.bytes["Far"]}};
  }
  // Starts the server and returns (not yet applied) two quads: "Quad" at the origin under
  // "Bulb" at height 1, and "Far" `far_x` along x under "FarBulb"; both lamps reach `range`.
  Scene StartWithTwoQuads(float far_x, float range) {
    server_ = testing::TestServer::Start(options_);
    blobs_ = v1::BlobService::NewStub(server_->channel());
    bake_ = v1::BakeService::NewStub(server_->channel());
    scenes_ = v1::SceneService::NewStub(server_->channel());
    const std::string mesh = EncodeMesh(testing::QuadMesh());
    EXPECT_TRUE(testing::UploadBlob(*blobs_, mesh).ok());
    Scene scene = testing::QuadScene(DigestOf(mesh), glm::vec3(0, 1, 0), kI);
    scene.lights["Bulb"].range = range;
    Model far = scene.models["Quad"];
    far.id = "Far";
    far.world = glm::translate(glm::mat4(1.0f), glm::vec3(far_x, 0, 0));
    scene.models[far.id] = far;
    Light far_bulb = scene.lights["Bulb"];
    far_bulb.id = "FarBulb";
    far_bulb.position = glm::vec3(far_x, 1, 0);
    scene.lights[far_bulb.id] = far_bulb;
    return scene;
  }
  // Applies `patch`; returns the new revision.
  std::string Apply(const v1::ScenePatch& patch) {
    grpc::ClientContext ctx;
    v1::ApplyPatchResponse resp;
    const grpc::Status st = scenes_->ApplyPatch(&ctx, patch, &resp);
    EXPECT_TRUE(st.ok()) << st.error_message();
    return resp.revision();
  }
  // A patch on `base` that upserts only `scene`'s light `id`.
  static v1::ScenePatch LightPatch(const std::string& base, const Scene& scene,
                                   const std::string& id) {
    v1::ScenePatch patch = testing::FullPatch("room", base, scene);
    patch.clear_upserts();
    for (v1::Entity& e : SceneToEntities(scene)) {
      if (e.has_light() && e.light().id() == id) *patch.add_upserts() = e;
    }
    return patch;
  }
  BakeRun Bake(const v1::BakeRequest& req) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
    auto reader = bake_->StartBake(&ctx, req);
    return Collect(reader.get());
  }
  bool ServerAnswers() {
    grpc::ClientContext ctx;
    v1::FindMissingBlobsRequest req;
    *req.add_digests() = ToProto(DigestOf("probe"));
    v1::FindMissingBlobsResponse resp;
    return blobs_->FindMissingBlobs(&ctx, req, &resp).ok() && resp.missing_size() == 1;
  }

  static constexpr float kI = 10.0f;  // candela
  std::filesystem::path dir_;
  ServerOptions options_;
  std::unique_ptr<testing::TestServer> server_;
  std::unique_ptr<v1::BlobService::Stub> blobs_;
  std::unique_ptr<v1::BakeService::Stub> bake_;
  std::unique_ptr<v1::SceneService::Stub> scenes_;
};

TEST_F(BakeServiceTest, CrashingWorkerFailsTheJobAndTheServerKeepsServing) {
  UseScriptWorker("kill -SEGV $$");
  const std::string rev = StartWithQuad();
  BakeRun run = Bake(Request(rev));
  EXPECT_EQ(run.status.error_code(), grpc::StatusCode::INTERNAL);
  EXPECT_THAT(run.status.error_message(), HasSubstr("bake worker killed by signal 11 (SIGSEGV)"));
  ASSERT_FALSE(run.events.empty()) << "the first event carries the job id";
  EXPECT_EQ(Attempts(), 2) << "retried exactly once";
  EXPECT_TRUE(ServerAnswers());
  // Errors are never cached: the same request runs the worker again.
  run = Bake(Request(rev));
  EXPECT_EQ(run.status.error_code(), grpc::StatusCode::INTERNAL);
  EXPECT_EQ(Attempts(), 4);
}

// A worker killed from outside (kill -9, as the OOM killer does) fails its job with a reason,
// while the daemon's health service and other RPCs keep answering.
TEST_F(BakeServiceTest, KilledWorkerFailsTheJobWhileHealthAnswersServing) {
  const std::filesystem::path pid_file = dir_ / "worker.pid";
  UseScriptWorker("echo $$ > " + pid_file.string() + "\necho 'progress 0.1000 gbuffer 0/0 Quad'\n" +
                  "sleep 60");
  const std::string rev = StartWithQuad();
  std::thread killer([&] {
    for (int i = 0; i < 400 && !std::filesystem::exists(pid_file); ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(25));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));  // the pid line is complete
    std::ifstream in(pid_file);
    pid_t pid = 0;
    in >> pid;
    EXPECT_GT(pid, 0);
    EXPECT_TRUE(testing::HealthServing(*server_)) << "health answers during the bake";
    if (pid > 0) ::kill(pid, SIGKILL);
  });
  BakeRun run = Bake(Request(rev));
  killer.join();
  EXPECT_FALSE(run.status.ok());
  EXPECT_THAT(run.status.error_message(), HasSubstr("signal 9 (SIGKILL)"));
  EXPECT_TRUE(testing::HealthServing(*server_));
  EXPECT_TRUE(ServerAnswers());
}

TEST_F(BakeServiceTest, WorkerStatusCodeSurvivesWithoutRetry) {
  UseScriptWorker(
      "echo 'progress 0.5000 direct 0/0 model Quad'\n"
      "echo \"error INVALID_ARGUMENT model 'Quad': mesh has no TEXCOORD_1\" >&2\nexit 2");
  BakeRun run = Bake(Request(StartWithQuad()));
  EXPECT_EQ(run.status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(run.status.error_message(), HasSubstr("model 'Quad': mesh has no TEXCOORD_1"));
  EXPECT_EQ(Attempts(), 1);
}

TEST_F(BakeServiceTest, UnknownSceneRevisionOrJobIsNotFound) {
  UseScriptWorker("exit 1");
  StartWithQuad();
  EXPECT_EQ(Bake(Request(std::string(64, 'a'))).status.error_code(), grpc::StatusCode::NOT_FOUND);
  v1::BakeRequest req = Request("");
  req.set_scene_id("nope");
  EXPECT_EQ(Bake(req).status.error_code(), grpc::StatusCode::NOT_FOUND);
  req = Request("");
  req.mutable_settings()->set_resolution(-1);
  BakeRun bad = Bake(req);
  EXPECT_EQ(bad.status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(bad.status.error_message(), HasSubstr("resolution"));
  grpc::ClientContext ctx;
  v1::CancelBakeRequest cancel;
  cancel.set_job_id("no-such-job");
  v1::CancelBakeResponse resp;
  EXPECT_EQ(bake_->CancelBake(&ctx, cancel, &resp).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(Attempts(), 0);
}

TEST_F(BakeServiceTest, CancelKillsTheWorkerAndEndsTheStreamCancelled) {
  UseScriptWorker("echo 'progress 0.1000 direct 0/0 slow'\nexec sleep 60");
  const std::string rev = StartWithQuad();
  const auto start = std::chrono::steady_clock::now();
  grpc::ClientContext ctx;
  auto reader = bake_->StartBake(&ctx, Request(rev));
  v1::BakeEvent ev;
  std::string job_id;
  while (reader->Read(&ev)) {
    if (job_id.empty()) job_id = ev.job_id();
    if (ev.has_progress() && ev.progress().stage() == "direct") break;
  }
  ASSERT_FALSE(job_id.empty());
  grpc::ClientContext cctx;
  v1::CancelBakeRequest cancel;
  cancel.set_job_id(job_id);
  v1::CancelBakeResponse resp;
  ASSERT_TRUE(bake_->CancelBake(&cctx, cancel, &resp).ok());
  EXPECT_TRUE(resp.cancelled());
  BakeRun rest = Collect(reader.get(), /*from_start=*/false);
  EXPECT_EQ(rest.status.error_code(), grpc::StatusCode::CANCELLED) << rest.status.error_message();
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(20));
  // Re-attaching to the cancelled job reports the same end.
  grpc::ClientContext wctx;
  v1::WatchBakeRequest watch;
  watch.set_job_id(job_id);
  auto wreader = bake_->WatchBake(&wctx, watch);
  EXPECT_EQ(Collect(wreader.get()).status.error_code(), grpc::StatusCode::CANCELLED);
  EXPECT_TRUE(ServerAnswers());
}

TEST_F(BakeServiceTest, WallClockLimitKillsARunawayWorker) {
  UseScriptWorker("exec sleep 60");
  options_.worker_wall_seconds = 1;
  BakeRun run = Bake(Request(StartWithQuad()));
  EXPECT_EQ(run.status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_THAT(run.status.error_message(), HasSubstr("wall-clock limit of 1 s"));
  EXPECT_EQ(Attempts(), 1) << "a timeout is not retried";
  EXPECT_TRUE(ServerAnswers());
}

// A serving worker that crashes in a job fails that job (retried once, in a new worker), and
// the next job gets a new worker too.
TEST_F(BakeServiceTest, CrashingServingWorkerIsReplaced) {
  UseServingScript("read job; read result; echo x >> " + (dir_ / "attempts").string() +
                   "; kill -SEGV $$");
  const std::string rev = StartWithQuad();
  BakeRun run = Bake(Request(rev));
  EXPECT_EQ(run.status.error_code(), grpc::StatusCode::INTERNAL);
  EXPECT_THAT(run.status.error_message(), HasSubstr("killed by signal 11 (SIGSEGV)"));
  EXPECT_EQ(Attempts(), 2) << "retried exactly once";
  EXPECT_TRUE(ServerAnswers());
  run = Bake(Request(rev));
  EXPECT_EQ(run.status.error_code(), grpc::StatusCode::INTERNAL);
  EXPECT_EQ(Attempts(), 4);
  EXPECT_GE(Lines("spawns"), 4) << "each crashed worker was replaced";
}

// A serving worker's job error keeps its code, is not retried, and the worker serves on.
TEST_F(BakeServiceTest, ServingWorkerErrorsKeepTheWorker) {
  UseServingScript("while read job && read result; do echo x >> " + (dir_ / "attempts").string() +
                   "; echo 'progress 0.5000 direct 0/0 half'; "
                   "echo 'error INVALID_ARGUMENT model 'Quad': bad (test)'; done");
  const std::string rev = StartWithQuad();
  for (int i = 1; i <= 2; ++i) {
    BakeRun run = Bake(Request(rev));
    EXPECT_EQ(run.status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(run.status.error_message(), HasSubstr("bad (test)"));
    EXPECT_EQ(Attempts(), i) << "a worker's own status code is not retried";
  }
  EXPECT_EQ(Lines("spawns"), 1) << "one worker served both jobs";
}

// A serving worker whose job fails on its device's side is replaced: its warm device may be
// broken. The error keeps its code and is not retried.
TEST_F(BakeServiceTest, ServingWorkerWithDeviceTroubleIsReplaced) {
  UseServingScript("while read job && read result; do echo x >> " + (dir_ / "attempts").string() +
                   "; echo 'error UNAVAILABLE Vulkan device lost (test)'; done");
  const std::string rev = StartWithQuad();
  for (int i = 1; i <= 2; ++i) {
    BakeRun run = Bake(Request(rev));
    EXPECT_EQ(run.status.error_code(), grpc::StatusCode::UNAVAILABLE);
    EXPECT_EQ(Attempts(), i);
  }
  // The replacement after the last job starts while the stream ends: give it a moment.
  for (int i = 0; i < 100 && Lines("spawns") < 3; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(Lines("spawns"), 3) << "the first worker, and one after each failed job";
}

// The real worker serves jobs in turn on its warm device, and its results are those of a
// worker started for the job alone.
TEST_F(BakeServiceTest, RealServingWorkerBakesJobsInTurnOnAWarmDevice) {
  std::string rev = StartWithQuad();
  std::map<int, std::string> bytes;
  for (const bool serving : {true, false}) {
    if (!serving) {  // the same bakes by a worker started for each job, from an empty store
      server_.reset();
      std::filesystem::remove_all(options_.store_dir);
      options_.serving_workers = false;
      rev = StartWithQuad();
    }
    for (const int res : {16, 20}) {
      v1::BakeRequest req = Request(rev);
      req.mutable_settings()->set_resolution(res);
      BakeRun run = Bake(req);
      ASSERT_TRUE(run.status.ok()) << run.status.error_message();
      ASSERT_TRUE(run.done.has_value());
      const v1::BakeStats& stats = run.done->stats();
      if (serving) {
        EXPECT_EQ(stats.worker_job(), res == 16 ? 1 : 2) << "one worker served both jobs";
        EXPECT_TRUE(stats.warm_device());
        bytes[res] = run.bytes["Quad"];
      } else {
        EXPECT_EQ(stats.worker_job(), 0);
        EXPECT_FALSE(stats.warm_device());
        EXPECT_EQ(run.bytes["Quad"], bytes[res]) << "the warm device changes no bit";
      }
    }
  }
}

// A serving worker keeps its last job's meshes, bake record and lightmaps (BlobMemo) for the
// next job: an incremental bake on it gives the bits a worker started for that job alone gives,
// the seam to the reused neighbour (read from the memo) included.
TEST_F(BakeServiceTest, AServingWorkersMemoChangesNoBit) {
  std::map<std::string, std::string> bytes[2];
  for (const bool serving : {true, false}) {
    options_.serving_workers = serving;
    v1::BakeStats stats;
    bytes[serving ? 0 : 1] = BakeTwoQuadsAndMoveFarBulb(&stats);
    EXPECT_EQ(stats.worker_job(), serving ? 2 : 0);
    EXPECT_EQ(stats.models_rebaked(), 1);
  }
  EXPECT_EQ(bytes[0], bytes[1]);
  EXPECT_NE(bytes[0]["Far0"], bytes[0]["Far1"]);
}

// A server whose workers read every job's meshes from the store as the bake needs them
// (--stream-meshes-above-mb 0) returns the same lightmap bytes, a full bake and an incremental one.
TEST_F(BakeServiceTest, WorkersStreamingTheirMeshesChangeNoBit) {
  std::map<std::string, std::string> bytes[2];
  for (const bool stream : {true, false}) {
    options_.stream_meshes_above_bytes = stream ? 0 : int64_t{256} << 20;
    v1::BakeStats stats;
    bytes[stream ? 0 : 1] = BakeTwoQuadsAndMoveFarBulb(&stats);
    EXPECT_EQ(stats.models_rebaked(), 1);
  }
  EXPECT_EQ(bytes[0], bytes[1]);
  EXPECT_FALSE(bytes[0]["Quad0"].empty());
}

// The real worker on lavapipe: one quad under a point light at height 1.
TEST_F(BakeServiceTest, RealBakeIsVerifiedCachedAndSkipsKnownLightmaps) {
  const glm::vec3 light(0.3f, 1.0f, -0.2f);
  const std::string rev = StartWithQuad(light);
  BakeRun first = Bake(Request(rev));
  ASSERT_TRUE(first.status.ok()) << first.status.error_message();
  ASSERT_EQ(first.ready.count("Quad"), 1u);
  const v1::LightmapReady ready = first.ready["Quad"];
  EXPECT_EQ(ready.width(), 16);
  EXPECT_FALSE(ready.unchanged());
  const std::string& bytes = first.bytes["Quad"];
  EXPECT_EQ(DigestOf(bytes), FromProto(ready.digest())) << "streamed bytes match the digest";
  auto lm = DecodeLightmap(bytes, "Quad");
  ASSERT_TRUE(lm.ok()) << lm.status();
  // E/pi of a point light: I cos(theta) / (pi d^2), texel (x, y) at u, v = (x+.5)/16, (y+.5)/16.
  for (int y = 0; y < 16; ++y) {
    for (int x = 0; x < 16; ++x) {
      const glm::vec3 p(2 * (x + 0.5f) / 16 - 1, 0, 2 * (y + 0.5f) / 16 - 1);
      const glm::vec3 d = light - p;
      const float want = kI * (d.y / glm::length(d)) / (3.14159265f * glm::dot(d, d));
      EXPECT_NEAR(lm->At(x, y).r, want, 0.03f * want) << x << "," << y;
    }
  }
  ASSERT_TRUE(first.done.has_value());
  EXPECT_FALSE(first.done->stats().cached());
  EXPECT_EQ(first.done->stats().lightmaps_sent(), 1);

  BakeRun second = Bake(Request(rev));
  ASSERT_TRUE(second.status.ok()) << second.status.error_message();
  ASSERT_TRUE(second.done.has_value());
  EXPECT_TRUE(second.done->stats().cached()) << "an identical bake comes from the action cache";
  EXPECT_EQ(second.bytes["Quad"], bytes);

  v1::BakeRequest known = Request(rev);
  (*known.mutable_known())["Quad"] = ready.digest().hash();
  BakeRun third = Bake(known);
  ASSERT_TRUE(third.status.ok());
  EXPECT_TRUE(third.ready["Quad"].unchanged());
  EXPECT_EQ(third.chunks, 0);
  EXPECT_EQ(third.done->stats().lightmaps_unchanged(), 1);

  // WatchBake re-attaches to the finished first job and replays its lightmap and Done.
  grpc::ClientContext wctx;
  v1::WatchBakeRequest watch;
  watch.set_job_id(first.events.front().job_id());
  auto wreader = bake_->WatchBake(&wctx, watch);
  BakeRun replay = Collect(wreader.get());
  ASSERT_TRUE(replay.status.ok());
  EXPECT_EQ(replay.bytes["Quad"], bytes);
  EXPECT_TRUE(replay.done.has_value());

  // After a restart the job record and its result are still there.
  server_ = testing::TestServer::Start(options_);
  bake_ = v1::BakeService::NewStub(server_->channel());
  grpc::ClientContext rctx;
  auto rreader = bake_->WatchBake(&rctx, watch);
  BakeRun after = Collect(rreader.get());
  ASSERT_TRUE(after.status.ok()) << after.status.error_message();
  EXPECT_EQ(after.bytes["Quad"], bytes);
}

// Two quads 20 m apart, each under its own lamp of 3 m range: moving one lamp re-bakes its quad
// and reuses the other's lightmap (issue 6), with both action keys and known_revision at work.
TEST_F(BakeServiceTest, AnEditRebakesIncrementallyFromTheParentRevisionsBake) {
  Scene scene = StartWithTwoQuads(20.0f, 3.0f);
  const std::string r0 = Apply(testing::FullPatch("room", "", scene));
  BakeRun first = Bake(Request(r0));
  ASSERT_TRUE(first.status.ok()) << first.status.error_message();
  ASSERT_EQ(first.ready.size(), 2u);
  EXPECT_EQ(first.done->stats().models_reused(), 0);

  scene.lights["FarBulb"].position = glm::vec3(20.5f, 1, 0);
  const std::string r1 = Apply(LightPatch(r0, scene, "FarBulb"));
  BakeRun second = Bake(Request(r1));
  ASSERT_TRUE(second.status.ok()) << second.status.error_message();
  EXPECT_EQ(second.done->stats().base_revision(), r0);
  EXPECT_FALSE(second.done->stats().device().empty()) << "the stats name the Vulkan device";
  EXPECT_EQ(second.done->stats().models_rebaked(), 1);
  EXPECT_EQ(second.done->stats().models_reused(), 1);
  EXPECT_TRUE(second.ready["Quad"].reused());
  EXPECT_TRUE(second.ready["Quad"].reused_from().empty()) << "from the base: the stats say it";
  EXPECT_EQ(second.bytes["Quad"], first.bytes["Quad"]) << "a reused lightmap keeps its bytes";
  EXPECT_FALSE(second.ready["Far"].reused());
  EXPECT_NE(second.bytes["Far"], first.bytes["Far"]);

  BakeRun again = Bake(Request(r1));
  EXPECT_TRUE(again.done->stats().cached()) << "the incremental result is cached for r1";

  // --exact has its own key: a full bake, whose lightmaps here equal the incremental ones (the
  // lamps' ranges keep them apart and there is no indirect light).
  v1::BakeRequest exact = Request(r1);
  exact.mutable_settings()->set_exact(true);
  BakeRun full = Bake(exact);
  ASSERT_TRUE(full.status.ok()) << full.status.error_message();
  EXPECT_FALSE(full.done->stats().cached());
  EXPECT_EQ(full.done->stats().models_reused(), 0);
  EXPECT_EQ(full.bytes["Quad"], first.bytes["Quad"]);
  EXPECT_EQ(full.bytes["Far"], second.bytes["Far"]);

  // known_revision: the lightmaps of r0's bake count as held.
  v1::BakeRequest known = Request(r1);
  known.set_known_revision(r0);
  BakeRun delta = Bake(known);
  ASSERT_TRUE(delta.status.ok()) << delta.status.error_message();
  EXPECT_TRUE(delta.ready["Quad"].unchanged());
  EXPECT_EQ(delta.ready["Quad"].digest().hash(), first.ready["Quad"].digest().hash());
  EXPECT_TRUE(delta.ready["Quad"].known_digest().empty()) << "unchanged: the digest says it";
  EXPECT_FALSE(delta.ready["Far"].unchanged());
  EXPECT_EQ(delta.ready["Far"].known_digest(), first.ready["Far"].digest().hash());
  EXPECT_EQ(delta.done->stats().lightmaps_sent(), 1);
  EXPECT_EQ(delta.done->stats().bytes_sent(), static_cast<int64_t>(second.bytes["Far"].size()))
      << "only the changed lightmap's bytes are streamed";
  // With the fingerprint of r0's lightmaps the client proves it holds them: the unchanged notice
  // leaves the digest out (and so do notices of digests the request lists itself).
  known.set_known_fingerprint(
      LightmapSetFingerprint({{"Quad", first.ready["Quad"].digest().hash()},
                              {"Far", first.ready["Far"].digest().hash()}}));
  BakeRun proven = Bake(known);
  ASSERT_TRUE(proven.status.ok()) << proven.status.error_message();
  EXPECT_TRUE(proven.ready["Quad"].unchanged());
  EXPECT_FALSE(proven.ready["Quad"].has_digest());
  EXPECT_EQ(proven.ready["Far"].digest().hash(), second.ready["Far"].digest().hash());
  known.set_known_fingerprint(std::string(64, 'b'));
  EXPECT_TRUE(Bake(known).ready["Quad"].has_digest()) << "a wrong fingerprint proves nothing";
  v1::BakeRequest listed = Request(r1);
  (*listed.mutable_known())["Quad"] = first.ready["Quad"].digest().hash();
  BakeRun by_list = Bake(listed);
  EXPECT_TRUE(by_list.ready["Quad"].unchanged());
  EXPECT_FALSE(by_list.ready["Quad"].has_digest());
  known.set_known_revision(std::string(64, 'a'));
  EXPECT_EQ(Bake(known).status.error_code(), grpc::StatusCode::NOT_FOUND);
}

}  // namespace
}  // namespace cloudgi
