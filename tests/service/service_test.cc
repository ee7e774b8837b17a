// Integration tests: blob and scene services and health over real gRPC on 127.0.0.1:0.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include "tests/service/service_test_util.h"

namespace cloudgi {
namespace {

using testing::FullPatch;
using ::testing::HasSubstr;
using testing::QuadMesh;
using testing::QuadScene;
using testing::TestServer;
using testing::UploadBlob;

class ServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("cloudgi_service_test");
    options_.store_dir = (dir_ / "store").string();
    options_.worker_path = CLOUDGI_WORKER_PATH;
    Restart();
  }
  void TearDown() override {
    server_.reset();
    std::filesystem::remove_all(dir_);
  }
  void Restart() {
    server_.reset();
    server_ = TestServer::Start(options_);
    ASSERT_NE(server_, nullptr);
    blobs_ = v1::BlobService::NewStub(server_->channel());
    scenes_ = v1::SceneService::NewStub(server_->channel());
  }
  std::vector<Digest> Missing(const std::vector<Digest>& ds) {
    grpc::ClientContext ctx;
    v1::FindMissingBlobsRequest req;
    for (const Digest& d : ds) *req.add_digests() = ToProto(d);
    v1::FindMissingBlobsResponse resp;
    EXPECT_TRUE(blobs_->FindMissingBlobs(&ctx, req, &resp).ok());
    std::vector<Digest> out;
    for (const auto& d : resp.missing()) out.push_back(FromProto(d));
    return out;
  }
  std::string ReadAll(const Digest& d, int64_t offset, int64_t limit, int* chunks,
                      grpc::Status* st) {
    grpc::ClientContext ctx;
    v1::ReadBlobRequest req;
    *req.mutable_digest() = ToProto(d);
    req.set_offset(offset);
    req.set_limit(limit);
    auto reader = blobs_->ReadBlob(&ctx, req);
    std::string out;
    v1::ReadBlobChunk c;
    *chunks = 0;
    while (reader->Read(&c)) {
      EXPECT_EQ(c.offset(), offset + static_cast<int64_t>(out.size()));
      EXPECT_LE(c.data().size(), 1u << 20);
      out += c.data();
      ++*chunks;
    }
    *st = reader->Finish();
    return out;
  }
  grpc::Status Apply(const v1::ScenePatch& p, v1::ApplyPatchResponse* resp) {
    grpc::ClientContext ctx;
    return scenes_->ApplyPatch(&ctx, p, resp);
  }
  // Uploads the quad mesh and returns the scene patch for a new scene.
  v1::ScenePatch QuadPatch(const std::string& base) {
    const std::string mesh = EncodeMesh(QuadMesh());
    EXPECT_TRUE(UploadBlob(*blobs_, mesh).ok());
    return FullPatch("room", base, QuadScene(DigestOf(mesh), glm::vec3(0, 1, 0), 10));
  }

  std::filesystem::path dir_;
  ServerOptions options_;
  std::unique_ptr<TestServer> server_;
  std::unique_ptr<v1::BlobService::Stub> blobs_;
  std::unique_ptr<v1::SceneService::Stub> scenes_;
};

TEST_F(ServiceTest, MultiChunkBlobRoundTrip) {
  std::string bytes(2 * (1 << 20) + 12345, '\0');
  for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>((i * 7919) >> 5);
  const Digest d = DigestOf(bytes);
  EXPECT_EQ(Missing({d}), std::vector<Digest>{d});
  ASSERT_TRUE(UploadBlob(*blobs_, bytes).ok());
  EXPECT_TRUE(Missing({d}).empty());
  int chunks = 0;
  grpc::Status st;
  EXPECT_EQ(ReadAll(d, 0, 0, &chunks, &st), bytes);
  EXPECT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(chunks, 3);
  EXPECT_EQ(ReadAll(d, 1000, 50, &chunks, &st), bytes.substr(1000, 50));
  ReadAll(DigestOf("absent"), 0, 0, &chunks, &st);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(ServiceTest, CorruptChunkIsDataLossAndNothingStored) {
  std::string bytes(1500000, 'a');
  const Digest d = DigestOf(bytes);
  bytes[1234567] = 'b';  // corrupted in transit
  const grpc::Status st = testing::WriteBlob(*blobs_, bytes, d);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::DATA_LOSS) << st.error_message();
  EXPECT_EQ(Missing({d}), std::vector<Digest>{d});
  // An oversized chunk is refused outright.
  const std::string big(1 << 20 | 1, 'c');
  EXPECT_EQ(testing::WriteBlob(*blobs_, big, DigestOf(big), big.size()).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
}

TEST_F(ServiceTest, ApplyPatchListsMissingBlobsInTextAndDetails) {
  const std::string mesh = EncodeMesh(QuadMesh());
  const Digest md = DigestOf(mesh);
  const v1::ScenePatch p = FullPatch("room", "", QuadScene(md, glm::vec3(0, 1, 0), 10));
  v1::ApplyPatchResponse resp;
  grpc::Status st = Apply(p, &resp);
  ASSERT_EQ(st.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << st.error_message();
  EXPECT_THAT(st.error_message(), HasSubstr(md.hash));
  v1::ApplyPatchResponse details;
  ASSERT_TRUE(details.ParseFromString(st.error_details()));
  ASSERT_EQ(details.missing_blobs_size(), 1);
  EXPECT_EQ(FromProto(details.missing_blobs(0)), md);
  ASSERT_TRUE(UploadBlob(*blobs_, mesh).ok());
  st = Apply(p, &resp);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_TRUE(IsValidHash(resp.revision()));
  EXPECT_EQ(resp.entities_changed(), 3);  // environment, light, model
}

TEST_F(ServiceTest, StaleBaseIsAborted) {
  v1::ApplyPatchResponse r1, r2;
  ASSERT_TRUE(Apply(QuadPatch(""), &r1).ok());
  // Same content again on top of the head: no change, same revision.
  ASSERT_TRUE(Apply(QuadPatch(r1.revision()), &r2).ok());
  EXPECT_EQ(r2.revision(), r1.revision());
  EXPECT_EQ(r2.entities_changed(), 0);
  // An empty base on an existing scene, or an unknown base, conflicts.
  grpc::Status st = Apply(QuadPatch(""), &r2);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::ABORTED);
  EXPECT_THAT(st.error_message(), HasSubstr(absl::StrCat("is not the head ", r1.revision())));
  v1::ScenePatch moved = QuadPatch(r1.revision());
  moved.mutable_upserts(1)->mutable_light()->set_intensity(20);
  ASSERT_TRUE(Apply(moved, &r2).ok());
  EXPECT_NE(r2.revision(), r1.revision());
  EXPECT_EQ(r2.entities_changed(), 1);
  EXPECT_EQ(Apply(QuadPatch(r1.revision()), &r2).error_code(), grpc::StatusCode::ABORTED);
}

TEST_F(ServiceTest, BadEntityAndUnknownRemovalAreInvalid) {
  v1::ScenePatch p = QuadPatch("");
  p.mutable_upserts(2)->mutable_model()->mutable_world()->mutable_m()->Resize(3, 0);
  v1::ApplyPatchResponse resp;
  grpc::Status st = Apply(p, &resp);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(st.error_message(),
              HasSubstr("model 'Quad': field world: expected 16 floats, got 3"));
  p = QuadPatch("");
  v1::EntityRef* gone = p.add_removals();
  gone->set_kind(v1::EntityRef::KIND_MODEL);
  gone->set_id("Ghost");
  st = Apply(p, &resp);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(st.error_message(), HasSubstr("removal of unknown entity 'model/Ghost'"));
  grpc::ClientContext ctx;
  v1::GetSceneRequest req;
  req.set_scene_id("room");
  v1::GetSceneResponse scene;
  EXPECT_EQ(scenes_->GetScene(&ctx, req, &scene).error_code(), grpc::StatusCode::NOT_FOUND)
      << "a rejected patch must not create the scene";
}

TEST_F(ServiceTest, RevisionsSurviveRestart) {
  v1::ScenePatch p = QuadPatch("");
  v1::ApplyPatchResponse r1, r2;
  ASSERT_TRUE(Apply(p, &r1).ok());
  Restart();
  grpc::ClientContext ctx;
  v1::GetSceneRequest req;
  req.set_scene_id("room");
  v1::GetSceneResponse scene;
  ASSERT_TRUE(scenes_->GetScene(&ctx, req, &scene).ok());
  EXPECT_EQ(scene.revision(), r1.revision());
  ASSERT_EQ(scene.entities_size(), 3);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(EntityKey(scene.entities(i).ref()), EntityKey(RefOf(p.upserts(i))));
    EXPECT_EQ(scene.entities(i).digest(), EntityDigest(p.upserts(i)));
  }
  // The restarted server accepts a patch on the revision it acknowledged before.
  v1::ScenePatch next;
  next.set_scene_id("room");
  next.set_base_revision(r1.revision());
  *next.add_removals() = RefOf(p.upserts(1));
  ASSERT_TRUE(Apply(next, &r2).ok());
  EXPECT_EQ(r2.entities_changed(), 1);
}

TEST_F(ServiceTest, HealthAnswersServing) { EXPECT_TRUE(testing::HealthServing(*server_)); }

TEST_F(ServiceTest, EmbeddedServerServesInProcess) {
  ServerOptions opts = options_;
  opts.store_dir = (dir_ / "embedded").string();
  auto embedded = EmbeddedServer::Start(opts);
  ASSERT_TRUE(embedded.ok()) << embedded.status();
  auto blobs = v1::BlobService::NewStub((*embedded)->Channel());
  const std::string bytes = "embedded blob";
  ASSERT_TRUE(UploadBlob(*blobs, bytes).ok());
  grpc::ClientContext ctx;
  v1::FindMissingBlobsRequest req;
  *req.add_digests() = ToProto(DigestOf(bytes));
  v1::FindMissingBlobsResponse resp;
  ASSERT_TRUE(blobs->FindMissingBlobs(&ctx, req, &resp).ok());
  EXPECT_EQ(resp.missing_size(), 0);
}

// The daemon binary: prints its bound port, serves, and exits 0 on SIGTERM.
TEST(ServerBinaryTest, PrintsPortServesAndStopsOnSigterm) {
  const auto dir = testing::MakeTempDir("cloudgi_server_binary_test");
  int out[2];
  ASSERT_EQ(pipe(out), 0);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, out[1], 1);
  posix_spawn_file_actions_addclose(&fa, out[0]);
  const std::string store = (dir / "store").string();
  std::vector<std::string> args = {CLOUDGI_SERVER_PATH, "--listen", "127.0.0.1:0",
                                   "--store",           store,      "--worker",
                                   CLOUDGI_WORKER_PATH};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&fa);
  close(out[1]);
  std::string line;
  char c;
  while (read(out[0], &c, 1) == 1 && c != '\n') line += c;
  close(out[0]);
  const std::string prefix = "cloudgi-server: listening on 127.0.0.1:";
  ASSERT_THAT(line, ::testing::StartsWith(prefix));
  const int port = std::stoi(line.substr(prefix.size()));
  auto blobs = v1::BlobService::NewStub(
      grpc::CreateChannel(absl::StrCat("127.0.0.1:", port), grpc::InsecureChannelCredentials()));
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  v1::FindMissingBlobsRequest req;
  *req.add_digests() = ToProto(DigestOf("x"));
  v1::FindMissingBlobsResponse resp;
  EXPECT_TRUE(blobs->FindMissingBlobs(&ctx, req, &resp).ok());
  EXPECT_EQ(resp.missing_size(), 1);
  kill(pid, SIGTERM);
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cloudgi
