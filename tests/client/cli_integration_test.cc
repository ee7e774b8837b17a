// Runs the built `cloudgi` binary end to end: embedded mode on the Cornell box, an unchanged
// re-run, a scene without lightmap UVs, remote mode against a real `cloudgi-server`, and
// `cloudgi minpatch` between two tagged revisions.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/image_files.h"
#include "common/image_io.h"
#include "common/lightmap.h"

namespace cloudgi {
namespace {

namespace fs = std::filesystem;

struct RunResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) {
    if (c == '\'') {
      q.append("'\\''");
    } else {
      q.push_back(c);
    }
  }
  q.push_back('\'');
  return q;
}

// Runs `cloudgi args...` with stdout and stderr captured in files (so stdout is not a TTY).
RunResult RunCloudgi(const std::vector<std::string>& args, const fs::path& scratch) {
  std::string cmd = Quote(CLOUDGI_BIN);
  for (const std::string& a : args) absl::StrAppend(&cmd, " ", Quote(a));
  const fs::path out = scratch / "stdout.txt", err = scratch / "stderr.txt";
  absl::StrAppend(&cmd, " >", Quote(out.string()), " 2>", Quote(err.string()), " </dev/null");
  const int status = std::system(cmd.c_str());
  RunResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = Slurp(out);
  r.err = Slurp(err);
  return r;
}

fs::path FreshDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / absl::StrCat("cloudgi_cli_", name, "_", getpid());
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// What a bake left in an output folder, checked against the EXR files themselves.
struct OutputCheck {
  std::map<std::string, std::string> digests;        // model id -> digest
  std::map<std::string, fs::file_time_type> mtimes;  // model id -> EXR mtime
};

void CheckOutput(const fs::path& out, int size, OutputCheck& check) {
  const nlohmann::json j = nlohmann::json::parse(Slurp(out / "lightmaps.json"), nullptr, false);
  ASSERT_TRUE(j.is_object()) << "lightmaps.json unreadable";
  ASSERT_TRUE(j.contains("revision") && j["revision"].is_string());
  ASSERT_TRUE(j.contains("models") && j["models"].is_array());
  ASSERT_EQ(j["models"].size(), 7u) << j.dump(2);
  for (const auto& m : j["models"]) {
    const std::string id = m["id"].get<std::string>();
    const fs::path file = out / m["file"].get<std::string>();
    EXPECT_EQ(m["uv_set"], "TEXCOORD_1");
    EXPECT_EQ(m["width"], size);
    EXPECT_EQ(m["height"], size);
    absl::StatusOr<Lightmap> lm = ReadLightmapExr(file.string());
    ASSERT_TRUE(lm.ok()) << id << ": " << lm.status();
    EXPECT_EQ(lm->width, size);
    EXPECT_EQ(lm->height, size);
    float sum = 0;
    for (int y = 0; y < lm->height; ++y) {
      for (int x = 0; x < lm->width; ++x) {
        const glm::vec3 c = lm->At(x, y);
        sum += c.r + c.g + c.b;
      }
    }
    EXPECT_GT(sum, 0.0f) << id << " is black";
    EXPECT_EQ(LightmapDigest(*lm).hash, m["digest"].get<std::string>()) << id;
    check.digests[id] = m["digest"].get<std::string>();
    check.mtimes[id] = fs::last_write_time(file);
  }
  EXPECT_GT(fs::file_size(out / "preview.png"), 100u);
}

fs::path CornellBox() {
  return fs::path(CLOUDGI_SOURCE_DIR) / "examples/cornell_box/cornell_box.gltf";
}

// One embedded bake shared by the tests below (lavapipe is slow; bake once).
class EmbeddedBakeTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(FreshDir("embedded"));
    first_ =
        new RunResult(RunCloudgi({"bake", CornellBox().string(), "-o", (*root_ / "out").string(),
                                  "--store", (*root_ / "store").string(), "--resolution", "32"},
                                 *root_));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete first_;
  }
  static fs::path* root_;
  static RunResult* first_;
};
fs::path* EmbeddedBakeTest::root_ = nullptr;
RunResult* EmbeddedBakeTest::first_ = nullptr;

TEST_F(EmbeddedBakeTest, WritesLightmapsManifestAndPreview) {
  ASSERT_TRUE(fs::exists(CornellBox())) << CornellBox();
  ASSERT_EQ(first_->exit_code, 0) << first_->out << first_->err;
  OutputCheck check;
  CheckOutput(*root_ / "out", 32, check);
  // Not a terminal: plain progress lines, no carriage returns; the summary says where.
  EXPECT_EQ(first_->out.find('\r'), std::string::npos);
  EXPECT_NE(first_->out.find("%] "), std::string::npos) << first_->out;
  EXPECT_NE(first_->out.find((*root_ / "out" / "lightmaps.json").string()), std::string::npos);
}

TEST_F(EmbeddedBakeTest, RerunWithoutChangesKeepsEveryFile) {
  ASSERT_EQ(first_->exit_code, 0) << first_->err;
  OutputCheck before, after;
  CheckOutput(*root_ / "out", 32, before);
  const RunResult again =
      RunCloudgi({"bake", CornellBox().string(), "-o", (*root_ / "out").string(), "--store",
                  (*root_ / "store").string(), "--resolution", "32"},
                 *root_);
  ASSERT_EQ(again.exit_code, 0) << again.out << again.err;
  CheckOutput(*root_ / "out", 32, after);
  EXPECT_EQ(after.digests, before.digests);
  EXPECT_EQ(after.mtimes, before.mtimes);  // nothing rewritten
  EXPECT_NE(again.out.find("0 entities sent"), std::string::npos) << again.out;
}

// The client states the lightmaps its manifest lists before it has read them back (it checks
// them while the server bakes): a file edited since, or cut short, is reported unchanged by the
// server, read from it and rewritten; a deleted one is not stated and comes in the stream. The
// untouched files keep their bytes and mtimes.
TEST_F(EmbeddedBakeTest, EditedAndMissingFilesAreRestored) {
  ASSERT_EQ(first_->exit_code, 0) << first_->err;
  const fs::path damaged = *root_ / "damaged";
  fs::copy(*root_ / "out", damaged, fs::copy_options::recursive);
  OutputCheck before;
  CheckOutput(damaged, 32, before);
  ASSERT_GE(before.digests.size(), 3u);
  const nlohmann::json j = nlohmann::json::parse(Slurp(damaged / "lightmaps.json"));
  const fs::path edited = damaged / j["models"][0]["file"].get<std::string>();
  const fs::path cut = damaged / j["models"][1]["file"].get<std::string>();
  const fs::path gone = damaged / j["models"][2]["file"].get<std::string>();
  {  // a valid EXR of other texels: only its digest tells
    absl::StatusOr<Lightmap> lm = ReadLightmapExr(edited.string());
    ASSERT_TRUE(lm.ok()) << lm.status();
    lm->Set(0, 0, lm->At(0, 0) + glm::vec3(1.0f));
    ASSERT_TRUE(WriteLightmapExr(*lm, edited.string()).ok());
  }
  fs::resize_file(cut, fs::file_size(cut) / 2);
  fs::remove(gone);
  const RunResult again = RunCloudgi({"bake", CornellBox().string(), "-o", damaged.string(),
                                      "--store", (*root_ / "store").string(), "--resolution", "32"},
                                     *root_);
  ASSERT_EQ(again.exit_code, 0) << again.out << again.err;
  EXPECT_NE(again.out.find("files: 3 written, 4 kept"), std::string::npos) << again.out;
  OutputCheck after;
  CheckOutput(damaged, 32, after);
  EXPECT_EQ(after.digests, before.digests);
  const std::set<std::string> rewritten = {j["models"][0]["id"], j["models"][1]["id"],
                                           j["models"][2]["id"]};
  for (const auto& [id, when] : before.mtimes) {
    if (!rewritten.count(id)) {
      EXPECT_EQ(after.mtimes.at(id), when) << id;
    }
  }
}

// The output folder names the revision it holds (known_revision), but holds it at other
// settings than the bake asked now: the server's bake of that revision at these settings has
// other digests, so the client reads those lightmaps (ReadBlob) instead of keeping its files.
// And a server without such a bake (NOT_FOUND) gets the folder's list instead.
TEST_F(EmbeddedBakeTest, AFolderOfOtherSettingsGetsTheRightLightmaps) {
  ASSERT_EQ(first_->exit_code, 0) << first_->err;
  const std::string store = (*root_ / "store").string();
  const fs::path at16 = *root_ / "at16", at16_again = *root_ / "at16_again";
  const auto bake = [&](const fs::path& out, const char* resolution) {
    return RunCloudgi({"bake", CornellBox().string(), "-o", out.string(), "--store", store,
                       "--resolution", resolution},
                      *root_);
  };
  RunResult r = bake(at16, "16");  // the revision at 16 texels: a new bake, no known_revision
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  fs::copy(*root_ / "out", at16_again, fs::copy_options::recursive);  // holds it at 32
  r = bake(at16_again, "16");  // known_revision finds the 16-texel bake: digests differ, read
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  OutputCheck want, got;
  CheckOutput(at16, 16, want);
  CheckOutput(at16_again, 16, got);
  EXPECT_EQ(got.digests, want.digests);
  const fs::path fresh_store = *root_ / "other_store", copy = *root_ / "copy";
  fs::copy(*root_ / "out", copy, fs::copy_options::recursive);
  r = RunCloudgi({"bake", CornellBox().string(), "-o", copy.string(), "--store",
                  fresh_store.string(), "--resolution", "32"},
                 *root_);  // a store that never baked it: NOT_FOUND, then the list
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  OutputCheck a, b;
  CheckOutput(*root_ / "out", 32, a);
  CheckOutput(copy, 32, b);
  EXPECT_EQ(a.digests, b.digests);
}

TEST_F(EmbeddedBakeTest, RemoteServerGivesTheSameLightmaps) {
  ASSERT_EQ(first_->exit_code, 0) << first_->err;
#ifndef CLOUDGI_SERVER_BIN
  GTEST_SKIP() << "cloudgi-server is not built";
#else
  OutputCheck embedded;
  CheckOutput(*root_ / "out", 32, embedded);
  const fs::path dir = FreshDir("remote");
  int pipe_fds[2];
  ASSERT_EQ(pipe(pipe_fds), 0);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    dup2(pipe_fds[1], 1);
    dup2(pipe_fds[1], 2);
    close(pipe_fds[0]);
    const std::string store = (dir / "server_store").string();
    execl(CLOUDGI_SERVER_BIN, CLOUDGI_SERVER_BIN, "--listen", "127.0.0.1:0", "--store",
          store.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  close(pipe_fds[1]);
  // The server prints the address it bound; wait up to 30 s for "127.0.0.1:<port>".
  std::string printed, port;
  const std::regex address(R"(127\.0\.0\.1:([1-9][0-9]*))");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (port.empty() && std::chrono::steady_clock::now() < deadline) {
    pollfd p{pipe_fds[0], POLLIN, 0};
    if (poll(&p, 1, 200) <= 0) continue;
    char buf[512];
    const ssize_t n = read(pipe_fds[0], buf, sizeof buf);
    if (n <= 0) break;
    printed.append(buf, static_cast<size_t>(n));
    std::smatch m;
    if (std::regex_search(printed, m, address)) port = m[1];
  }
  // Keep draining the server's output so it never blocks on a full pipe.
  fcntl(pipe_fds[0], F_SETFL, O_NONBLOCK);
  RunResult r;
  if (!port.empty()) {
    r = RunCloudgi({"bake", CornellBox().string(), "-o", (dir / "out").string(), "--server",
                    absl::StrCat("127.0.0.1:", port), "--resolution", "32"},
                   dir);
  }
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
  close(pipe_fds[0]);
  ASSERT_FALSE(port.empty()) << "cloudgi-server printed no address: " << printed;
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  OutputCheck remote;
  CheckOutput(dir / "out", 32, remote);
  EXPECT_EQ(remote.digests, embedded.digests);
  fs::remove_all(dir);
#endif
}

// Editing one material sends one entity; an editor whose saved revision is no longer the head
// (someone else synced in between) is re-based on the head and still succeeds.
TEST_F(EmbeddedBakeTest, EditSendsOneEntityAndAStaleEditorIsRebased) {
  ASSERT_EQ(first_->exit_code, 0) << first_->err;
  nlohmann::json gltf = nlohmann::json::parse(Slurp(CornellBox()), nullptr, false);
  ASSERT_TRUE(gltf.is_object());
  ASSERT_TRUE(gltf.contains("materials") && gltf["materials"].size() > 1);
  gltf["materials"][1]["pbrMetallicRoughness"]["baseColorFactor"] = {0.5, 0.1, 0.1, 1.0};
  fs::create_directories(*root_ / "edited");
  const fs::path edited = *root_ / "edited" / "cornell_box.gltf";
  std::ofstream(edited) << gltf.dump();

  const std::string store = (*root_ / "store").string();
  // A second editor (its own output folder, no saved state) edits the shared scene.
  RunResult r = RunCloudgi({"bake", edited.string(), "-o", (*root_ / "out_b").string(), "--store",
                            store, "--resolution", "32"},
                           *root_);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("1 entities sent"), std::string::npos) << r.out;
  // The first editor's state still names the old head: ABORTED -> re-base -> one entity again.
  r = RunCloudgi({"bake", CornellBox().string(), "-o", (*root_ / "out").string(), "--store", store,
                  "--resolution", "32"},
                 *root_);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("1 entities sent"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("re-based"), std::string::npos) << r.out;
  OutputCheck check;
  CheckOutput(*root_ / "out", 32, check);
}

nlohmann::json ReadJson(const fs::path& p) {
  return nlohmann::json::parse(Slurp(p), nullptr, false);
}

// model id -> digest of a lightmaps.json.
std::map<std::string, std::string> Digests(const nlohmann::json& manifest) {
  std::map<std::string, std::string> out;
  for (const auto& m : manifest["models"]) out[m["id"]] = m["digest"];
  return out;
}

// The Cornell box baked twice into one output folder, tagged v1 and v2; v2 moves the tall box
// 10 cm and renames the short box (a removal and an addition).
class MinpatchTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(FreshDir("minpatch"));
    nlohmann::json gltf = nlohmann::json::parse(Slurp(CornellBox()), nullptr, false);
    for (auto& node : gltf["nodes"]) {
      if (node.value("name", "") == "short_box") node["name"] = "small_box";
      if (node.value("name", "") == "tall_box")
        node["translation"][0] = node["translation"][0].get<double>() + 0.1;
    }
    fs::create_directories(*root_ / "v2");
    std::ofstream(*root_ / "v2" / "cornell_box.gltf") << gltf.dump();
    v1_ = new RunResult(Bake(CornellBox(), "v1"));
    v1_manifest_ = new nlohmann::json(ReadJson(*root_ / "out" / "lightmaps.json"));
    mtimes_ = new std::map<std::string, fs::file_time_type>;
    std::error_code ec;  // no folder when the bake failed; SetUp reports that
    for (const auto& e : fs::directory_iterator(*root_ / "out" / "lightmaps", ec)) {
      (*mtimes_)[e.path().filename().string()] = fs::last_write_time(e.path());
    }
    v2_ = new RunResult(Bake(*root_ / "v2" / "cornell_box.gltf", "v2"));
    v2_manifest_ = new nlohmann::json(ReadJson(*root_ / "out" / "lightmaps.json"));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete v1_;
    delete v2_;
    delete v1_manifest_;
    delete v2_manifest_;
    delete mtimes_;
  }
  static RunResult Bake(const fs::path& scene, const std::string& tag) {
    return RunCloudgi(
        {"bake", scene.string(), "-o", (*root_ / "out").string(), "--store",
         (*root_ / "store").string(), "--resolution", "16", "--bounces", "0", "--tag", tag},
        *root_);
  }
  // `cloudgi minpatch ARGS -o <root>/<patch> --state <out>` with the bakes' store and settings.
  static RunResult Minpatch(std::vector<std::string> args, const std::string& patch) {
    args.insert(args.begin(), "minpatch");
    for (const std::string& a :
         {std::string("-o"), (*root_ / patch).string(), std::string("--state"),
          (*root_ / "out").string(), std::string("--store"), (*root_ / "store").string(),
          std::string("--resolution"), std::string("16"), std::string("--bounces"),
          std::string("0")}) {
      args.push_back(a);
    }
    return RunCloudgi(args, *root_);
  }
  void SetUp() override {
    ASSERT_EQ(v1_->exit_code, 0) << v1_->out << v1_->err;
    ASSERT_EQ(v2_->exit_code, 0) << v2_->out << v2_->err;
  }
  static fs::path* root_;
  static RunResult *v1_, *v2_;
  static nlohmann::json *v1_manifest_, *v2_manifest_;
  static std::map<std::string, fs::file_time_type>* mtimes_;  // v1's EXRs by file name
};
fs::path* MinpatchTest::root_ = nullptr;
RunResult* MinpatchTest::v1_ = nullptr;
RunResult* MinpatchTest::v2_ = nullptr;
nlohmann::json* MinpatchTest::v1_manifest_ = nullptr;
nlohmann::json* MinpatchTest::v2_manifest_ = nullptr;
std::map<std::string, fs::file_time_type>* MinpatchTest::mtimes_ = nullptr;

// The second bake sent only the edited entities, recorded its tag, rewrote only the lightmaps
// whose digest changed and removed the renamed model's file.
TEST_F(MinpatchTest, EditedBakeIsIncrementalAndTagged) {
  EXPECT_NE(v2_->out.find("2 entities sent, 1 removed"), std::string::npos) << v2_->out;
  const nlohmann::json tags = ReadJson(*root_ / "out" / ".cloudgi" / "tags.json");
  EXPECT_EQ(tags, (nlohmann::json{{"v1", (*v1_manifest_)["revision"]},
                                  {"v2", (*v2_manifest_)["revision"]}}));
  const auto before = Digests(*v1_manifest_), after = Digests(*v2_manifest_);
  EXPECT_FALSE(fs::exists(*root_ / "out" / "lightmaps" / "short_box.exr"));
  for (const auto& m : (*v2_manifest_)["models"]) {
    const std::string id = m["id"], file = fs::path(m["file"].get<std::string>()).filename();
    if (before.count(id) == 0 || before.at(id) != after.at(id)) continue;
    EXPECT_EQ(fs::last_write_time(*root_ / "out" / "lightmaps" / file), mtimes_->at(file))
        << id << " kept its digest, so its file is not rewritten";
  }
  EXPECT_TRUE((*v2_manifest_).contains("models_rebaked")) << v2_manifest_->dump(2);
}

TEST_F(MinpatchTest, PatchHoldsExactlyTheLightmapsThatDiffer) {
  const RunResult r = Minpatch({"--from", "v1", "--to", "v2"}, "patch");
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const auto from = Digests(*v1_manifest_), to = Digests(*v2_manifest_);
  const fs::path patch = *root_ / "patch";
  const nlohmann::json delta = ReadJson(patch / "manifest_delta.json");
  ASSERT_TRUE(delta.is_object()) << Slurp(patch / "manifest_delta.json");
  EXPECT_EQ(delta["scene_id"], "cornell_box");
  EXPECT_EQ(delta["from"], (*v1_manifest_)["revision"]);
  EXPECT_EQ(delta["to"], (*v2_manifest_)["revision"]);
  EXPECT_EQ(delta["removed"],
            (nlohmann::json{{{"model_id", "short_box"}, {"digest", from.at("short_box")}}}));
  EXPECT_EQ(delta["added"], (nlohmann::json{{{"model_id", "small_box"},
                                             {"file", "lightmaps/small_box.exr"},
                                             {"digest", to.at("small_box")}}}));
  std::set<std::string> changed, want_changed, files, want_files = {"small_box.exr"};
  for (const auto& c : delta["changed"]) {
    const std::string id = c["model_id"];
    changed.insert(id);
    EXPECT_EQ(c["from_digest"], from.at(id));
    EXPECT_EQ(c["to_digest"], to.at(id));
    EXPECT_EQ(c["file"], absl::StrCat("lightmaps/", id, ".exr"));
  }
  for (const auto& [id, digest] : to) {
    if (from.count(id) != 0 && from.at(id) != digest) {
      want_changed.insert(id);
      want_files.insert(id + ".exr");
    }
  }
  EXPECT_EQ(changed, want_changed);
  EXPECT_TRUE(want_changed.count("tall_box")) << "the moved box's own lightmap changed";
  // The patch's EXRs are the to-revision's lightmaps, and all that was downloaded.
  int64_t bytes = 0, canonical = 0;
  for (const auto& e : fs::directory_iterator(patch / "lightmaps")) {
    const std::string name = e.path().filename().string();
    files.insert(name);
    absl::StatusOr<Lightmap> lm = ReadLightmapExr(e.path().string());
    ASSERT_TRUE(lm.ok()) << lm.status();
    const std::string id = fs::path(name).stem().string();
    EXPECT_EQ(LightmapDigest(*lm).hash, to.at(id)) << id;
    bytes += static_cast<int64_t>(fs::file_size(e.path()));
    canonical += static_cast<int64_t>(EncodeLightmap(*lm).size());
  }
  EXPECT_EQ(files, want_files);
  std::set<std::string> top;
  for (const auto& e : fs::directory_iterator(patch)) top.insert(e.path().filename().string());
  EXPECT_EQ(top, (std::set<std::string>{"lightmaps", "manifest_delta.json", "summary.json"}));
  const nlohmann::json summary = ReadJson(patch / "summary.json");
  EXPECT_EQ(summary["from"], delta["from"]);
  EXPECT_EQ(summary["to"], delta["to"]);
  EXPECT_EQ(summary["empty"], false);
  EXPECT_EQ(summary["lightmaps_in_patch"], want_files.size());
  EXPECT_EQ(summary["patch_bytes"],
            bytes + static_cast<int64_t>(fs::file_size(patch / "manifest_delta.json")));
  EXPECT_EQ(summary["bytes_downloaded"], canonical) << "only the patch's lightmaps travelled";
  EXPECT_TRUE(summary.contains("models_rebaked") && summary.contains("models_reused"));
  EXPECT_GE(summary["wall_seconds"].get<double>(), 0.0);
  // The same patch with a revision digest instead of a tag, and a detailed exit code.
  const RunResult again = Minpatch(
      {"--from", (*v1_manifest_)["revision"], "--to", "v2", "--detailed-exitcode"}, "patch");
  EXPECT_EQ(again.exit_code, 3) << again.out << again.err;
  EXPECT_EQ(ReadJson(patch / "manifest_delta.json"), delta);
}

// Between a revision and itself the patch is empty and replaces an earlier, fuller one.
TEST_F(MinpatchTest, EmptyPatchAndExitCodes) {
  ASSERT_EQ(Minpatch({"--from", "v1", "--to", "v2"}, "same").exit_code, 0);
  ASSERT_TRUE(fs::exists(*root_ / "same" / "lightmaps"));
  RunResult r = Minpatch({"--from", "v2", "--to", "HEAD"}, "same");
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const nlohmann::json summary = ReadJson(*root_ / "same" / "summary.json");
  EXPECT_EQ(summary["empty"], true);
  EXPECT_EQ(summary["lightmaps_in_patch"], 0);
  EXPECT_EQ(summary["bytes_downloaded"], 0);
  const nlohmann::json delta = ReadJson(*root_ / "same" / "manifest_delta.json");
  EXPECT_EQ(delta["from"], delta["to"]);
  EXPECT_TRUE(delta["added"].empty() && delta["changed"].empty() && delta["removed"].empty());
  EXPECT_FALSE(fs::exists(*root_ / "same" / "lightmaps")) << "the earlier patch is replaced";
  r = Minpatch({"--from", "v2", "--to", "v2", "--detailed-exitcode"}, "same");
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  r = Minpatch({"--from", "v2", "--to", "v1", "--detailed-exitcode"}, "same");
  EXPECT_EQ(r.exit_code, 3) << r.out << r.err;
}

TEST_F(MinpatchTest, UnknownTagAndForeignFolderFailInOneLine) {
  RunResult r = Minpatch({"--from", "v9", "--to", "v2"}, "unknown");
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "not one line: " << r.err;
  EXPECT_NE(r.err.find("'v9'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("tags.json"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(*root_ / "unknown"));
  fs::create_directories(*root_ / "mine");
  std::ofstream(*root_ / "mine" / "notes.txt") << "keep me";
  r = Minpatch({"--from", "v1", "--to", "v2"}, "mine");
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_NE(r.err.find("not a patch folder"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::exists(*root_ / "mine" / "notes.txt"));
  r = Minpatch({"--from", "v1"}, "usage");
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("--to"), std::string::npos) << r.err;
}

TEST(CliErrorsTest, MissingLightmapUvNamesTheMesh) {
  const fs::path box = fs::path(CLOUDGI_KHRONOS_DIR) / "Box.gltf";
  if (!fs::exists(box)) GTEST_SKIP() << box << " is absent";
  const fs::path dir = FreshDir("box");
  const RunResult r = RunCloudgi(
      {"bake", box.string(), "-o", (dir / "out").string(), "--store", (dir / "store").string()},
      dir);
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  ASSERT_FALSE(r.err.empty());
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "not one line: " << r.err;
  EXPECT_EQ(r.err.rfind("cloudgi: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("'Mesh'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("TEXCOORD_1"), std::string::npos) << r.err;
  fs::remove_all(dir);
}

// A bake that cannot fit its memory budget is refused before it starts, naming the flag, and
// writes nothing.
TEST(CliErrorsTest, MemoryBudgetTooSmallIsRefusedNamingTheFlag) {
  const fs::path dir = FreshDir("budget");
  const RunResult r = RunCloudgi({"bake", CornellBox().string(), "-o", (dir / "out").string(),
                                  "--store", (dir / "store").string(), "--memory-budget", "64M"},
                                 dir);
  EXPECT_EQ(r.exit_code, 1) << r.out << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "not one line: " << r.err;
  EXPECT_NE(r.err.find("--memory-budget"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("over the memory budget of 64 MiB"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out" / "lightmaps.json"));
  fs::remove_all(dir);
}

TEST(CliErrorsTest, UsageAndHelp) {
  const fs::path dir = FreshDir("usage");
  RunResult r = RunCloudgi({"bake"}, dir);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("cloudgi: "), std::string::npos);
  r = RunCloudgi({"--help"}, dir);
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("usage: cloudgi"), std::string::npos);
  EXPECT_NE(r.out.find("--detailed-exitcode"), std::string::npos);
  r = RunCloudgi({"minpatch", "--help"}, dir);
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("--from"), std::string::npos);
  r = RunCloudgi({"bake", "--help"}, dir);
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("--resolution"), std::string::npos);
  r = RunCloudgi({"bake", "nope.gltf", "-o", (dir / "o").string(), "--store", (dir / "s").string()},
                 dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("nope.gltf"), std::string::npos) << r.err;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace cloudgi
