// Client::Bake over a channel whose bake streams break (a client interceptor cancels them and
// reports UNAVAILABLE, as a dropped connection does): the client re-attaches with WatchBake to
// the same job, and the output equals an unbroken bake's byte for byte.
#include <grpcpp/create_channel.h>
#include <grpcpp/support/client_interceptor.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <fstream>
#include <functional>
#include <mutex>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "client/client.h"
#include "tests/client/test_server.h"

namespace cloudgi {
namespace {

namespace fs = std::filesystem;
namespace exp = grpc::experimental;

// What the bake streams carried, and where to cut them.
struct StreamLog {
  std::mutex mu;
  std::vector<std::string> methods;                             // per stream, in order
  std::vector<std::map<std::string, std::string>> watch_known;  // per WatchBake
  std::set<std::string> job_ids;
  std::pair<std::string, std::string> first_received;  // stream 1's first model, digest
  int progress_after_first_cut = 0;
  // Cut stream `stream` after this event; `readies` counts its LightmapReady events so far.
  std::function<bool(size_t stream, int readies)> cut = [](size_t, int) { return false; };

  bool Cut(size_t stream, const v1::BakeEvent& ev, int& readies) {
    if (ev.has_lightmap() && ++readies == 1 && stream == 1) {
      first_received = {ev.lightmap().model_id(), ev.lightmap().digest().hash()};
    }
    if (stream > 0 && ev.has_progress()) ++progress_after_first_cut;
    return cut(stream, readies);
  }
};

class CuttingInterceptor : public exp::Interceptor {
 public:
  CuttingInterceptor(exp::ClientRpcInfo* info, StreamLog* log) : info_(info), log_(log) {
    const std::string method = info->method();
    bake_ = method.find("/cloudgi.v1.BakeService/") == 0;
    if (!bake_) return;
    std::lock_guard<std::mutex> lock(log_->mu);
    stream_ = log_->methods.size();
    log_->methods.push_back(method.substr(method.rfind('/') + 1));
  }

  void Intercept(exp::InterceptorBatchMethods* methods) override {
    using P = exp::InterceptionHookPoints;
    if (bake_ && methods->QueryInterceptionHookPoint(P::PRE_SEND_MESSAGE) &&
        log_->methods[stream_] == "WatchBake") {
      const auto* req = static_cast<const v1::WatchBakeRequest*>(methods->GetSendMessage());
      std::lock_guard<std::mutex> lock(log_->mu);
      if (req != nullptr) log_->watch_known.emplace_back(req->known().begin(), req->known().end());
    }
    if (bake_ && methods->QueryInterceptionHookPoint(P::POST_RECV_MESSAGE) && !cut_) {
      // No message at the end of the stream.
      const auto* ev = static_cast<const v1::BakeEvent*>(methods->GetRecvMessage());
      std::lock_guard<std::mutex> lock(log_->mu);
      if (ev != nullptr && !ev->job_id().empty()) log_->job_ids.insert(ev->job_id());
      if (ev != nullptr && log_->Cut(stream_, *ev, readies_)) {
        cut_ = true;
        info_->client_context()->TryCancel();
      }
    }
    if (cut_ && methods->QueryInterceptionHookPoint(P::POST_RECV_STATUS)) {
      *methods->GetRecvStatus() =
          grpc::Status(grpc::StatusCode::UNAVAILABLE, "connection reset (test)");
    }
    methods->Proceed();
  }

 private:
  exp::ClientRpcInfo* info_;
  StreamLog* log_;
  bool bake_ = false, cut_ = false;
  size_t stream_ = 0;
  int readies_ = 0;
};

class CuttingFactory : public exp::ClientInterceptorFactoryInterface {
 public:
  explicit CuttingFactory(StreamLog* log) : log_(log) {}
  exp::Interceptor* CreateClientInterceptor(exp::ClientRpcInfo* info) override {
    return new CuttingInterceptor(info, log_);
  }

 private:
  StreamLog* log_;
};

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::shared_ptr<grpc::Channel> CuttingChannel(const testing::TestServer& server, StreamLog* log) {
  std::vector<std::unique_ptr<exp::ClientInterceptorFactoryInterface>> factories;
  factories.push_back(std::make_unique<CuttingFactory>(log));
  return exp::CreateCustomChannelWithInterceptors(
      absl::StrCat("127.0.0.1:", testing::PortOf(server)), grpc::InsecureChannelCredentials(),
      grpc::ChannelArguments(), std::move(factories));
}

// A worker script that counts its starts in <dir>/attempts, then runs `body`.
fs::path CountingWorker(const fs::path& dir, const std::string& body) {
  const fs::path worker = dir / "worker.sh";
  std::ofstream(worker) << "#!/bin/sh\necho x >> " << (dir / "attempts").string() << "\n"
                        << body << "\n";
  ::chmod(worker.c_str(), 0755);
  return worker;
}

// Syncs and bakes `scene` into `out`.
absl::StatusOr<BakeResult> SyncAndBake(Client& client, const ImportedScene& scene,
                                       const fs::path& out, const ProgressFn& progress) {
  absl::StatusOr<SyncResult> sync = client.Sync("room", scene, out.string());
  if (!sync.ok()) return sync.status();
  BakeSettings settings;
  settings.resolution = 16;
  return client.Bake("room", sync->revision, settings, scene, out.string(), progress);
}

TEST(ReattachTest, BrokenStreamsReattachToTheSameJobAndWriteTheSameFiles) {
  const fs::path dir = testing::TempDir("cloudgi_reattach_test");
  const ImportedScene scene = testing::TwoQuads();
  // The reference: an unbroken bake on a server and store of its own.
  int64_t ref_request_bytes = 0;
  {
    auto ref = testing::StartTestServer(ServerOptions{.store_dir = (dir / "ref_store").string(),
                                                      .worker_path = CLOUDGI_WORKER_PATH});
    ASSERT_NE(ref, nullptr);
    Client client(testing::ChannelOf(*ref), "ref");
    absl::StatusOr<BakeResult> baked = SyncAndBake(client, scene, dir / "ref_out", nullptr);
    ASSERT_TRUE(baked.ok()) << baked.status();
    EXPECT_EQ(baked->reattaches, 0);
    ref_request_bytes = baked->request_bytes;
    EXPECT_GT(ref_request_bytes, 0);
  }
  // The worker counts its starts, so a second bake of the job would show.
  const fs::path worker =
      CountingWorker(dir, absl::StrCat("exec ", CLOUDGI_WORKER_PATH, " \"$@\""));
  auto server = testing::StartTestServer(
      ServerOptions{.store_dir = (dir / "store").string(), .worker_path = worker.string()});
  ASSERT_NE(server, nullptr);
  // StartBake is cut after its first event (the job queued or running); the first WatchBake
  // at its second LightmapReady, before that lightmap's chunks.
  StreamLog log;
  log.cut = [](size_t stream, int readies) { return stream == 0 || (stream == 1 && readies == 2); };
  Client client(CuttingChannel(*server, &log), "cut");
  int updates = 0;
  absl::StatusOr<BakeResult> baked =
      SyncAndBake(client, scene, dir / "out", [&](const ProgressUpdate&) { ++updates; });
  ASSERT_TRUE(baked.ok()) << baked.status();

  // One job, started once, watched twice; the second watch held the lightmap the first one
  // completed, and the lightmap cut mid-way came again.
  EXPECT_EQ(baked->reattaches, 2);
  EXPECT_EQ(log.methods, (std::vector<std::string>{"StartBake", "WatchBake", "WatchBake"}));
  EXPECT_EQ(log.job_ids, (std::set<std::string>{baked->job_id}));
  EXPECT_EQ(Slurp(dir / "attempts"), "x\n") << "the worker ran once";
  ASSERT_EQ(log.watch_known.size(), 2u);
  EXPECT_TRUE(log.watch_known[0].empty());
  ASSERT_FALSE(log.first_received.first.empty());
  EXPECT_EQ(log.watch_known[1], (std::map<std::string, std::string>{log.first_received}));
  EXPECT_EQ(baked->stats.lightmaps_unchanged(), 1) << "the last stream skipped what we held";
  EXPECT_EQ(baked->stats.lightmaps_sent(), 1);
  EXPECT_GT(log.progress_after_first_cut, 0) << "progress continues after a re-attach";
  EXPECT_GT(updates, 1);
  // The wire counts cover every stream: the WatchBake requests too, and the events by kind add
  // up to all of them.
  EXPECT_GT(baked->request_bytes, ref_request_bytes);
  int64_t by_kind = 0;
  for (const auto& [kind, bytes] : baked->event_bytes_by_kind) by_kind += bytes;
  EXPECT_EQ(by_kind, baked->event_bytes);
  EXPECT_GT(baked->event_bytes_by_kind["chunk"], 0);

  // The same files as the unbroken bake, byte for byte.
  EXPECT_EQ(Slurp(dir / "out" / "lightmaps.json"), Slurp(dir / "ref_out" / "lightmaps.json"));
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir / "ref_out" / "lightmaps")) {
    const fs::path mine = dir / "out" / "lightmaps" / e.path().filename();
    ASSERT_TRUE(fs::exists(mine)) << mine;
    EXPECT_EQ(Slurp(mine), Slurp(e.path())) << mine;
    ++files;
  }
  EXPECT_EQ(files, 2);
  server.reset();
  fs::remove_all(dir);
}

// UNAVAILABLE that the job itself ended with (its worker found no device) is not a broken
// connection: one re-attach replays it, and the client reports it without baking again.
TEST(ReattachTest, AJobsOwnUnavailableEndIsReportedAfterOneReattach) {
  const fs::path dir = testing::TempDir("cloudgi_reattach_test");
  const fs::path worker = CountingWorker(dir,
                                         "echo 'progress 0.1000 direct 0/0 Quad'\n"
                                         "echo 'error UNAVAILABLE no Vulkan device (test)' >&2\n"
                                         "exit 2");
  auto server = testing::StartTestServer(ServerOptions{.store_dir = (dir / "store").string(),
                                                       .worker_path = worker.string(),
                                                       .serving_workers = false});
  ASSERT_NE(server, nullptr);
  StreamLog log;
  Client client(CuttingChannel(*server, &log), "plain");
  absl::StatusOr<BakeResult> baked = SyncAndBake(client, testing::TwoQuads(), dir / "out", nullptr);
  EXPECT_EQ(baked.status().code(), absl::StatusCode::kUnavailable) << baked.status();
  EXPECT_NE(baked.status().message().find("no Vulkan device (test)"), absl::string_view::npos)
      << baked.status();
  EXPECT_EQ(log.methods, (std::vector<std::string>{"StartBake", "WatchBake"}));
  EXPECT_EQ(log.job_ids.size(), 1u);
  EXPECT_EQ(Slurp(dir / "attempts"), "x\n");
  server.reset();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace cloudgi
