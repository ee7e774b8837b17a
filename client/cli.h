// The `cloudgi` command line: argument parsing, the `bake` command (import -> sync -> bake
// -> lightmaps, manifest and preview in the output folder) and `minpatch` (client/minpatch.h).
#ifndef CLOUDGI_CLIENT_CLI_H_
#define CLOUDGI_CLIENT_CLI_H_

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "client/progress.h"
#include "common/scene.h"
#include "server/service/embedded.h"

namespace cloudgi {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;
inline constexpr int kExitPatchNotEmpty = 3;  // `minpatch --detailed-exitcode`

// What every command that bakes takes: the server, the scene and the bake settings.
struct BakeOptions {
  std::string server;    // HOST:PORT; empty = embedded
  std::string store;     // embedded store folder
  std::string scene_id;  // bake: default the scene file's stem; minpatch: the state's scene
  BakeSettings settings{.bounces = BakeSettings::kDefaultCliBounces};
  bool help = false;
};

struct BakeCommand : BakeOptions {
  std::string scene_path;
  std::string out_dir;
  std::string tag;  // after the bake, <out_dir>/.cloudgi/tags.json maps it to the revision
};

struct MinpatchCommand : BakeOptions {
  std::string from, to;            // a revision digest, a tag of state_dir, or HEAD
  std::string patch_dir;           // -o
  std::string state_dir;           // --state: an output folder of `cloudgi bake` (tags, scene id)
  bool detailed_exitcode = false;  // exit 0 for an empty patch, kExitPatchNotEmpty otherwise
};

// Parse the arguments after "bake" / "minpatch". INVALID_ARGUMENT (a usage error) names the
// flag. `default_store` is used when --store is absent.
absl::StatusOr<BakeCommand> ParseBakeArgs(const std::vector<std::string>& args,
                                          const std::string& default_store);
absl::StatusOr<MinpatchCommand> ParseMinpatchArgs(const std::vector<std::string>& args,
                                                  const std::string& default_store);

// ~/.cache/cloudgi, or $XDG_CACHE_HOME/cloudgi; empty when neither HOME nor XDG_CACHE_HOME
// is set.
std::string DefaultStoreDir();

std::string MainUsage();
std::string BakeUsage();
std::string MinpatchUsage();

// A connection: the embedded server (if any) must outlive the channel it hands out.
struct Connection {
  std::unique_ptr<EmbeddedServer> embedded;
  std::shared_ptr<grpc::Channel> channel;
  std::string identity;  // "embedded:<abs store>" or "grpc://HOST:PORT" (client/client.h)
};
// --server, else an embedded server over --store.
absl::StatusOr<Connection> Connect(const BakeOptions& options);

// Progress on stdout: a redrawn bar on a terminal, plain lines otherwise.
ProgressPrinter StdoutProgress();
// Prints "cloudgi: <first line of the reason>" on stderr; returns kExitFailure.
int ReportFailure(const absl::Status& status);

// Runs `cloudgi bake`; returns the process exit code. Progress and results go to stdout,
// a one-line reason for any failure to stderr.
int RunBake(const BakeCommand& cmd);

// The whole CLI: dispatches on argv[1].
int CliMain(int argc, char** argv);

}  // namespace cloudgi

#endif  // CLOUDGI_CLIENT_CLI_H_
