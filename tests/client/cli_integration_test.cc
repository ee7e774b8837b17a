// Runs the built `cloudgi` binary end to end: embedded mode on the Cornell box, an unchanged
// re-run, a scene without lightmap UVs, and remote mode against a real `cloudgi-server`.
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
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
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
