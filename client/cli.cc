#include "client/cli.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {

absl::Status Usage(absl::string_view message) { return absl::InvalidArgumentError(message); }

absl::StatusOr<int> ParseSize(const std::string& flag, const std::string& value, int lo) {
  int v = 0;
  if (!absl::SimpleAtoi(value, &v) || v < lo || v > BakeSettings::kMaxSizeLimit) {
    return Usage(absl::StrCat(flag, ": expected an integer in [", lo, ", ",
                              BakeSettings::kMaxSizeLimit, "], got '", value, "'"));
  }
  return v;
}

// "512M", "8G", "1.5G", "2048" (a bare number is MiB): bytes, within the wire's
// [64 MiB, 16 TiB].
absl::StatusOr<int64_t> ParseBytes(const std::string& flag, const std::string& value) {
  std::string number = value;
  double unit = 1 << 20;
  if (!number.empty()) {
    const char suffix = static_cast<char>(std::toupper(static_cast<unsigned char>(number.back())));
    const std::string units = "KMGT";
    if (const size_t k = units.find(suffix); k != std::string::npos) {
      unit = std::ldexp(1.0, 10 * static_cast<int>(k + 1));
      number.pop_back();
    }
  }
  double v = 0;
  if (!absl::SimpleAtod(number, &v) || !(v * unit >= std::ldexp(64.0, 20)) ||
      !(v * unit <= std::ldexp(16.0, 40))) {
    return Usage(absl::StrCat(flag,
                              ": expected a size from 64M to 16T (e.g. 512M, 8G; a bare "
                              "number is MiB), got '",
                              value, "'"));
  }
  return static_cast<int64_t>(v * unit);
}

absl::Status ApplyFlag(const std::string& flag, const std::string& value, BakeCommand& cmd) {
  if (flag == "-o" || flag == "--output") {
    cmd.out_dir = value;
  } else if (flag == "--server") {
    if (value.empty() || value.find(':') == std::string::npos) {
      return Usage(absl::StrCat("--server: expected HOST:PORT, got '", value, "'"));
    }
    cmd.server = value;
  } else if (flag == "--store") {
    cmd.store = value;
  } else if (flag == "--scene-id") {
    if (value.empty()) return Usage("--scene-id: must not be empty");
    cmd.scene_id = value;
  } else if (flag == "--texel-density") {
    float v = 0;
    if (!absl::SimpleAtof(value, &v) || !(v > 0) || v > 1e6f) {
      return Usage(
          absl::StrCat("--texel-density: expected texels per metre > 0, got '", value, "'"));
    }
    cmd.settings.texel_density = v;
  } else if (flag == "--resolution") {
    ASSIGN_OR_RETURN(cmd.settings.resolution, ParseSize(flag, value, 1));
  } else if (flag == "--min-size") {
    ASSIGN_OR_RETURN(cmd.settings.min_size, ParseSize(flag, value, 1));
  } else if (flag == "--max-size") {
    ASSIGN_OR_RETURN(cmd.settings.max_size, ParseSize(flag, value, 1));
  } else if (flag == "--bounces") {
    int v = 0;
    if (!absl::SimpleAtoi(value, &v) || v < 0 || v > 16) {
      return Usage(absl::StrCat("--bounces: expected an integer in [0, 16], got '", value, "'"));
    }
    cmd.settings.bounces = v;
  } else if (flag == "--supersample") {
    int v = 0;
    if (!absl::SimpleAtoi(value, &v) || v < 1 || v > 8) {
      return Usage(absl::StrCat("--supersample: expected an integer in [1, 8], got '", value, "'"));
    }
    cmd.settings.supersample = v;
  } else if (flag == "--tile-size" || flag == "--margin") {
    float v = 0;
    if (!absl::SimpleAtof(value, &v) || !(v >= 0) || v > 1e6f) {
      return Usage(absl::StrCat(flag, ": expected metres in [0, 1e6], got '", value, "'"));
    }
    (flag == "--tile-size" ? cmd.settings.tile_size : cmd.settings.tile_margin) = v;
  } else if (flag == "--memory-budget") {
    ASSIGN_OR_RETURN(cmd.settings.memory_budget_bytes, ParseBytes(flag, value));
  } else if (flag == "--indirect-scale") {
    float v = 0;
    if (!absl::SimpleAtof(value, &v) || !(v > 0) || v > 1) {
      return Usage(
          absl::StrCat("--indirect-scale: expected a number in (0, 1], got '", value, "'"));
    }
    cmd.settings.indirect_resolution_scale = v;
  } else {
    return Usage(absl::StrCat("unknown option '", flag, "'"));
  }
  return absl::OkStatus();
}

}  // namespace

std::string DefaultStoreDir() {
  if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg != nullptr && *xdg == '/') {
    return (std::filesystem::path(xdg) / "cloudgi").string();
  }
  if (const char* home = std::getenv("HOME"); home != nullptr && *home != '\0') {
    return (std::filesystem::path(home) / ".cache" / "cloudgi").string();
  }
  return "";
}

std::string MainUsage() {
  return "usage: cloudgi <command> [options]\n"
         "\n"
         "CloudGI bakes lightmaps for glTF scenes, on a remote server or an embedded one.\n"
         "\n"
         "commands:\n"
         "  bake SCENE.gltf|.glb -o OUT   bake a scene's lightmaps into OUT\n"
         "\n"
         "Run 'cloudgi bake --help' for the bake options.\n";
}

std::string BakeUsage() {
  return absl::StrCat(
      "usage: cloudgi bake SCENE.gltf|.glb -o OUT [options]\n"
      "\n"
      "Syncs the scene to a server (only what changed since the last run), bakes it and writes\n"
      "OUT/lightmaps/<model>.exr (linear half-float, E/pi in cd/m^2, on TEXCOORD_1),\n"
      "OUT/lightmaps.json and OUT/preview.png.\n"
      "\n"
      "options:\n"
      "  -o, --output DIR       output folder (required)\n"
      "  --server HOST:PORT     bake on a cloudgi-server; default: an embedded server\n"
      "  --store DIR            embedded server's store (default ~/.cache/cloudgi)\n"
      "  --scene-id ID          scene id on the server (default: the file's stem)\n"
      "  --texel-density N      lightmap texels per metre (default ",
      BakeSettings::kDefaultTexelDensity,
      ")\n"
      "  --resolution N         the same N x N lightmap for every model (overrides density)\n"
      "  --min-size N           smallest lightmap side (default ",
      BakeSettings::kDefaultMinSize,
      ")\n"
      "  --max-size N           largest lightmap side (default ",
      BakeSettings::kDefaultMaxSize,
      ")\n"
      "  --supersample N        G-buffer samples per texel per axis, 1..8 (default ",
      BakeSettings::kDefaultSupersample,
      ")\n"
      "  --bounces N            indirect light bounces, 0..16; 0 = direct light and sky (default ",
      BakeSettings::kDefaultCliBounces,
      ")\n"
      "  --indirect-scale F     surfel raster side / lightmap side, (0, 1] (default ",
      BakeSettings::kDefaultIndirectResolutionScale,
      ")\n"
      "  --memory-budget SIZE   peak memory the bake plans for, e.g. 8G or 512M (default: 3/4 of\n"
      "                         the baking machine's memory); a bake that cannot fit is refused\n"
      "  --tile-size M          tiled indirect light: grid side in metres (default 0: automatic,\n"
      "                         untiled when the bake fits the memory budget)\n"
      "  --margin M             tiled indirect light: safety margin around each tile, metres\n"
      "                         (default 0: automatic, 4 coarse surfel spacings, at least 8 m)\n"
      "  -h, --help             show this help\n");
}

absl::StatusOr<BakeCommand> ParseBakeArgs(const std::vector<std::string>& args,
                                          const std::string& default_store) {
  BakeCommand cmd;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (arg == "-h" || arg == "--help") {
      cmd.help = true;
      return cmd;
    }
    if (arg.size() > 1 && arg[0] == '-') {
      std::string flag = arg, value;
      if (const size_t eq = arg.find('='); eq != std::string::npos && arg.rfind("--", 0) == 0) {
        flag = arg.substr(0, eq);
        value = arg.substr(eq + 1);
      } else if (i + 1 < args.size()) {
        value = args[++i];
      } else {
        return Usage(absl::StrCat(arg, ": missing value"));
      }
      RETURN_IF_ERROR(ApplyFlag(flag, value, cmd));
    } else if (cmd.scene_path.empty()) {
      cmd.scene_path = arg;
    } else {
      return Usage(absl::StrCat("unexpected argument '", arg, "' (one scene per run)"));
    }
  }
  if (cmd.scene_path.empty()) return Usage("missing the scene file (SCENE.gltf or .glb)");
  if (cmd.out_dir.empty()) return Usage("missing -o OUT (the output folder)");
  if (cmd.settings.min_size > cmd.settings.max_size) {
    return Usage(absl::StrCat("--min-size ", cmd.settings.min_size, " exceeds --max-size ",
                              cmd.settings.max_size));
  }
  if (cmd.scene_id.empty()) cmd.scene_id = std::filesystem::path(cmd.scene_path).stem().string();
  if (cmd.store.empty()) cmd.store = default_store;
  if (cmd.server.empty() && cmd.store.empty()) {
    return Usage("no --store given and no HOME to default to ~/.cache/cloudgi");
  }
  return cmd;
}

}  // namespace cloudgi
