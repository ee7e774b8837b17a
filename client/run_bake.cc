// `cloudgi bake`: import -> connect (remote or embedded) -> sync -> bake -> preview -> summary
// [-> tag]; and the CLI's dispatch on its command.
#include <sys/ioctl.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/cli.h"
#include "client/client.h"
#include "client/minpatch.h"
#include "client/preview.h"
#include "common/gltf_import.h"
#include "common/image_files.h"
#include "common/image_io.h"
#include "common/status_macros.h"
#include "server/service/embedded.h"

namespace cloudgi {
namespace {

namespace fs = std::filesystem;

bool IsLoopback(const std::string& host_port) {
  const std::string host = host_port.substr(0, host_port.rfind(':'));
  return host == "localhost" || host.rfind("127.", 0) == 0 || host == "[::1]";
}

absl::Status WritePreview(const ImportedScene& scene, const BakeResult& baked,
                          const std::string& path) {
  ASSIGN_OR_RETURN(const PreviewImage img, RenderPreview(scene, baked.lightmaps));
  return WritePng(path, img.width, img.height, 3, img.rgb);
}

void PrintSummary(const BakeCommand& cmd, const SyncResult& sync, const BakeResult& baked,
                  double seconds) {
  int64_t texels = 0;
  for (const auto& [id, lm] : baked.lightmaps) texels += int64_t{lm.width} * lm.height;
  const fs::path out(cmd.out_dir);
  std::printf("cloudgi: baked scene '%s' (revision %s) in %.1f s%s\n", cmd.scene_id.c_str(),
              sync.revision.substr(0, 12).c_str(), seconds,
              baked.stats.cached() ? " (from the server's cache)" : "");
  std::printf("  models: %zu, texels: %lld, lightmaps sent: %d, unchanged: %d\n",
              baked.lightmaps.size(), static_cast<long long>(texels), baked.stats.lightmaps_sent(),
              baked.stats.lightmaps_unchanged());
  std::printf(
      "  files: %d written, %d kept; sync sent %d entities, %d removals, %d blobs (%lld B)\n",
      baked.files_written, baked.files_kept, sync.upserts, sync.removals, sync.blobs_uploaded,
      static_cast<long long>(sync.bytes_uploaded));
  if (!baked.stats.base_revision().empty()) {
    std::printf("  incremental from revision %s: %d re-baked, %d reused\n",
                baked.stats.base_revision().substr(0, 12).c_str(), baked.stats.models_rebaked(),
                baked.stats.models_reused());
  }
  for (const ManifestWarning& w : baked.manifest.warnings) {
    std::printf("  warning: %s: %s\n", w.entity_id.c_str(), w.message.c_str());
  }
  std::printf("  lightmaps: %s\n  manifest:  %s\n  preview:   %s\n",
              (out / "lightmaps").string().c_str(), (out / "lightmaps.json").string().c_str(),
              (out / "preview.png").string().c_str());
}

absl::Status Run(const BakeCommand& cmd) {
  const auto start = std::chrono::steady_clock::now();
  ASSIGN_OR_RETURN(const ImportedScene scene, ImportGltf(cmd.scene_path));
  std::error_code ec;
  fs::create_directories(cmd.out_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat(cmd.out_dir, ": ", ec.message()));
  ASSIGN_OR_RETURN(Connection conn, Connect(cmd));
  Client client(conn.channel, conn.identity);
  ASSIGN_OR_RETURN(const SyncResult sync, client.Sync(cmd.scene_id, scene, cmd.out_dir));
  std::printf("synced scene '%s': revision %s, %d entities sent, %d removed, %d blobs uploaded%s\n",
              cmd.scene_id.c_str(), sync.revision.substr(0, 12).c_str(), sync.upserts,
              sync.removals, sync.blobs_uploaded,
              sync.rebased ? " (re-based on the server's head)" : "");
  std::fflush(stdout);
  ProgressPrinter printer = StdoutProgress();
  absl::StatusOr<BakeResult> baked =
      client.Bake(cmd.scene_id, sync.revision, cmd.settings, scene, cmd.out_dir,
                  [&](const ProgressUpdate& p) { printer.Update(p); });
  printer.Finish();
  RETURN_IF_ERROR(baked.status());
  RETURN_IF_ERROR(WritePreview(scene, *baked, (fs::path(cmd.out_dir) / "preview.png").string()));
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  PrintSummary(cmd, sync, *baked, seconds);
  if (!cmd.tag.empty()) {
    RETURN_IF_ERROR(SaveTag(cmd.out_dir, cmd.tag, sync.revision));
    std::printf("  tag:       %s -> %s (%s)\n", cmd.tag.c_str(), sync.revision.c_str(),
                TagsPath(cmd.out_dir).c_str());
  }
  return absl::OkStatus();
}

// Parses a command's arguments: a usage error or --help ends the run with its exit code.
template <typename Command>
std::optional<int> Parse(const absl::StatusOr<Command>& cmd, const std::string& name,
                         const std::string& usage) {
  if (!cmd.ok()) {
    std::fprintf(stderr, "cloudgi: %s (try 'cloudgi %s --help')\n",
                 std::string(cmd.status().message()).c_str(), name.c_str());
    return kExitUsage;
  }
  if (cmd->help) {
    std::printf("%s", usage.c_str());
    return kExitOk;
  }
  return std::nullopt;
}

}  // namespace

absl::StatusOr<Connection> Connect(const BakeOptions& options) {
  Connection c;
  if (options.server.empty()) {
    std::error_code ec;
    fs::create_directories(options.store, ec);
    const fs::path store = fs::weakly_canonical(fs::absolute(options.store), ec);
    ASSIGN_OR_RETURN(c.embedded, EmbeddedServer::Start(ServerOptions{.store_dir = store.string()}));
    c.channel = c.embedded->Channel();
    c.identity = absl::StrCat("embedded:", store.string());
    return c;
  }
  if (!IsLoopback(options.server)) {
    std::fprintf(stderr, "cloudgi: warning: connecting to %s without TLS\n",
                 options.server.c_str());
  }
  c.channel = grpc::CreateChannel(options.server, grpc::InsecureChannelCredentials());
  if (!c.channel->WaitForConnected(std::chrono::system_clock::now() + std::chrono::seconds(10))) {
    return absl::UnavailableError(absl::StrCat("cannot reach server ", options.server));
  }
  c.identity = absl::StrCat("grpc://", options.server);
  return c;
}

ProgressPrinter StdoutProgress() {
  const bool tty = isatty(fileno(stdout)) != 0;
  winsize ws{};  // the terminal's width for the bar (80 when unknown)
  const bool wide = tty && ioctl(fileno(stdout), TIOCGWINSZ, &ws) == 0 && ws.ws_col >= 20;
  return ProgressPrinter(stdout, tty, wide ? ws.ws_col : 80);
}

int ReportFailure(const absl::Status& status) {
  // One line: the first line of the reason (worker errors may carry more).
  std::string reason(status.message());
  if (const size_t nl = reason.find('\n'); nl != std::string::npos) reason.resize(nl);
  std::fflush(stdout);
  std::fprintf(stderr, "cloudgi: %s\n", reason.c_str());
  return kExitFailure;
}

int RunBake(const BakeCommand& cmd) {
  const absl::Status st = Run(cmd);
  return st.ok() ? kExitOk : ReportFailure(st);
}

int CliMain(int argc, char** argv) {
  const std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty()) {
    std::fprintf(stderr, "%s", MainUsage().c_str());
    return kExitUsage;
  }
  if (args[0] == "-h" || args[0] == "--help" || args[0] == "help") {
    std::printf("%s", MainUsage().c_str());
    return kExitOk;
  }
  const std::vector<std::string> rest(args.begin() + 1, args.end());
  if (args[0] == "bake") {
    absl::StatusOr<BakeCommand> cmd = ParseBakeArgs(rest, DefaultStoreDir());
    if (std::optional<int> code = Parse(cmd, "bake", BakeUsage())) return *code;
    return RunBake(*cmd);
  }
  if (args[0] == "minpatch") {
    absl::StatusOr<MinpatchCommand> cmd = ParseMinpatchArgs(rest, DefaultStoreDir());
    if (std::optional<int> code = Parse(cmd, "minpatch", MinpatchUsage())) return *code;
    return RunMinpatch(*cmd);
  }
  std::fprintf(stderr, "cloudgi: unknown command '%s' (try 'cloudgi --help')\n", args[0].c_str());
  return kExitUsage;
}

}  // namespace cloudgi
