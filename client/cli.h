// The `cloudgi` command line: argument parsing and the `bake` command (import -> sync -> bake
// -> lightmaps, manifest and preview in the output folder).
#ifndef CLOUDGI_CLIENT_CLI_H_
#define CLOUDGI_CLIENT_CLI_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/scene.h"

namespace cloudgi {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

struct BakeCommand {
  std::string scene_path;
  std::string out_dir;
  std::string server;    // HOST:PORT; empty = embedded
  std::string store;     // embedded store folder
  std::string scene_id;  // default: the scene file's stem
  BakeSettings settings{.bounces = BakeSettings::kDefaultCliBounces};
  bool help = false;
};

// Parses the arguments after "bake". INVALID_ARGUMENT (a usage error) names the flag.
// `default_store` is used when --store is absent.
absl::StatusOr<BakeCommand> ParseBakeArgs(const std::vector<std::string>& args,
                                          const std::string& default_store);

// ~/.cache/cloudgi, or $XDG_CACHE_HOME/cloudgi; empty when neither HOME nor XDG_CACHE_HOME
// is set.
std::string DefaultStoreDir();

std::string MainUsage();
std::string BakeUsage();

// Runs `cloudgi bake`; returns the process exit code. Progress and results go to stdout,
// a one-line reason for any failure to stderr.
int RunBake(const BakeCommand& cmd);

// The whole CLI: dispatches on argv[1].
int CliMain(int argc, char** argv);

}  // namespace cloudgi

#endif  // CLOUDGI_CLIENT_CLI_H_
