#include "client/cli.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <optional>
#include <set>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "client/sync_state.h"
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

// The flags every baking command shares; std::nullopt when `flag` is not one of them.
std::optional<absl::Status> ApplyOptionFlag(const std::string& flag, const std::string& value,
                                            BakeOptions& opt) {
  BakeSettings& settings = opt.settings;
  if (flag == "--server") {
    if (value.empty() || value.find(':') == std::string::npos) {
      return Usage(absl::StrCat("--server: expected HOST:PORT, got '", value, "'"));
    }
    opt.server = value;
  } else if (flag == "--store") {
    opt.store = value;
  } else if (flag == "--scene-id") {
    if (value.empty()) return Usage("--scene-id: must not be empty");
    opt.scene_id = value;
  } else if (flag == "--texel-density") {
    float v = 0;
    if (!absl::SimpleAtof(value, &v) || !(v > 0) || v > 1e6f) {
      return Usage(
          absl::StrCat("--texel-density: expected texels per metre > 0, got '", value, "'"));
    }
    settings.texel_density = v;
  } else if (flag == "--resolution") {
    ASSIGN_OR_RETURN(settings.resolution, ParseSize(flag, value, 1));
  } else if (flag == "--min-size") {
    ASSIGN_OR_RETURN(settings.min_size, ParseSize(flag, value, 1));
  } else if (flag == "--max-size") {
    ASSIGN_OR_RETURN(settings.max_size, ParseSize(flag, value, 1));
  } else if (flag == "--bounces") {
    int v = 0;
    if (!absl::SimpleAtoi(value, &v) || v < 0 || v > 16) {
      return Usage(absl::StrCat("--bounces: expected an integer in [0, 16], got '", value, "'"));
    }
    settings.bounces = v;
  } else if (flag == "--supersample") {
    int v = 0;
    if (!absl::SimpleAtoi(value, &v) || v < 1 || v > 8) {
      return Usage(absl::StrCat("--supersample: expected an integer in [1, 8], got '", value, "'"));
    }
    settings.supersample = v;
  } else if (flag == "--tile-size" || flag == "--margin") {
    float v = 0;
    if (!absl::SimpleAtof(value, &v) || !(v >= 0) || v > 1e6f) {
      return Usage(absl::StrCat(flag, ": expected metres in [0, 1e6], got '", value, "'"));
    }
    (flag == "--tile-size" ? settings.tile_size : settings.tile_margin) = v;
  } else if (flag == "--memory-budget") {
    ASSIGN_OR_RETURN(settings.memory_budget_bytes, ParseBytes(flag, value));
  } else if (flag == "--indirect-scale") {
    float v = 0;
    if (!absl::SimpleAtof(value, &v) || !(v > 0) || v > 1) {
      return Usage(
          absl::StrCat("--indirect-scale: expected a number in (0, 1], got '", value, "'"));
    }
    settings.indirect_resolution_scale = v;
  } else if (flag == "--exact") {
    settings.exact = true;
  } else if (flag == "--reuse-threshold") {
    // 0 is refused: on the wire it means "the default", and no reuse at all is --exact.
    float v = 0;
    if (!absl::SimpleAtof(value, &v) || !(v > 0) || v > 1) {
      return Usage(absl::StrCat(
          "--reuse-threshold: expected a fraction in (0, 1] (no reuse at all is --exact), got '",
          value, "'"));
    }
    settings.reuse_threshold = v;
  } else {
    return std::nullopt;
  }
  return absl::OkStatus();
}

// Walks `args`: -h/--help sets `help` and stops; a flag in `switches` takes no value; any other
// flag takes "--flag=value" or the next argument; the rest go to `positional`.
absl::Status WalkArgs(
    const std::vector<std::string>& args, const std::set<std::string>& switches, bool& help,
    const std::function<absl::Status(const std::string&, const std::string&)>& apply,
    const std::function<absl::Status(const std::string&)>& positional) {
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (arg == "-h" || arg == "--help") {
      help = true;
      return absl::OkStatus();
    }
    if (arg.size() < 2 || arg[0] != '-') {
      RETURN_IF_ERROR(positional(arg));
      continue;
    }
    std::string flag = arg, value;
    const size_t eq = arg.rfind("--", 0) == 0 ? arg.find('=') : std::string::npos;
    if (eq != std::string::npos) {
      flag = arg.substr(0, eq);
      value = arg.substr(eq + 1);
      if (switches.count(flag) != 0) return Usage(absl::StrCat(flag, ": takes no value"));
    } else if (switches.count(flag) != 0) {
      // A switch: no value.
    } else if (i + 1 < args.size()) {
      value = args[++i];
    } else {
      return Usage(absl::StrCat(arg, ": missing value"));
    }
    RETURN_IF_ERROR(apply(flag, value));
  }
  return absl::OkStatus();
}

// Checks and defaults shared by the baking commands, after every flag is applied.
absl::Status FinishOptions(BakeOptions& opt, const std::string& default_store) {
  if (opt.settings.min_size > opt.settings.max_size) {
    return Usage(absl::StrCat("--min-size ", opt.settings.min_size, " exceeds --max-size ",
                              opt.settings.max_size));
  }
  if (opt.store.empty()) opt.store = default_store;
  if (opt.server.empty() && opt.store.empty()) {
    return Usage("no --store given and no HOME to default to ~/.cache/cloudgi");
  }
  return absl::OkStatus();
}

// A minpatch endpoint: a revision digest, HEAD, or a tag (which needs --state to look it up).
absl::Status CheckRevisionArg(const std::string& flag, std::string& value, bool have_state) {
  if (value.empty()) return Usage(absl::StrCat("missing ", flag, " REV|TAG|HEAD"));
  if (IsRevisionDigest(absl::AsciiStrToLower(value))) {
    value = absl::AsciiStrToLower(value);
    return absl::OkStatus();
  }
  if (value == "HEAD") return absl::OkStatus();
  if (!ValidateTagName(value).ok()) {
    return Usage(absl::StrCat(flag, ": '", value,
                              "' is neither a revision (64 hex digits), HEAD nor a tag name"));
  }
  if (!have_state) {
    return Usage(absl::StrCat(flag, ": '", value,
                              "' is a tag; tags live in OUT/.cloudgi/tags.json, so pass --state "
                              "OUT"));
  }
  return absl::OkStatus();
}

// The bake settings flags, shared by the usage texts of bake and minpatch.
std::string SettingsUsage() {
  return absl::StrCat(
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
      "  --exact                no incremental reuse: bake every lightmap for this revision\n"
      "  --reuse-threshold F    an incremental bake keeps a model's earlier lightmap while the\n"
      "                         bound on its irradiance change stays below F of its mean,\n"
      "                         (0, 1] (default ",
      BakeSettings::kDefaultReuseThreshold, ")\n");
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
  return absl::StrCat(
      "usage: cloudgi <command> [options]\n"
      "\n"
      "CloudGI bakes lightmaps for glTF scenes, on a remote server or an embedded one.\n"
      "\n"
      "commands:\n"
      "  bake SCENE.gltf|.glb -o OUT   bake a scene's lightmaps into OUT (incremental: only\n"
      "                                what an edit affects is re-baked, unless --exact)\n"
      "  minpatch --from REV --to REV -o PATCH\n"
      "                                write only the lightmaps that differ between two\n"
      "                                revisions' bakes, with a manifest delta and a summary\n"
      "\n"
      "exit codes: 0 success, 1 failure (one line on stderr), 2 usage error;\n"
      "  minpatch --detailed-exitcode: 0 empty patch, ",
      kExitPatchNotEmpty,
      " non-empty patch\n"
      "\n"
      "Run 'cloudgi bake --help' or 'cloudgi minpatch --help' for their options.\n");
}

std::string BakeUsage() {
  return absl::StrCat(
      "usage: cloudgi bake SCENE.gltf|.glb -o OUT [options]\n"
      "\n"
      "Syncs the scene to a server (only what changed since the last run), bakes it and writes\n"
      "OUT/lightmaps/<model>.exr (linear half-float, E/pi in cd/m^2, on TEXCOORD_1),\n"
      "OUT/lightmaps.json and OUT/preview.png. Lightmaps that did not change keep their files.\n"
      "\n"
      "options:\n"
      "  -o, --output DIR       output folder (required)\n"
      "  --server HOST:PORT     bake on a cloudgi-server; default: an embedded server\n"
      "  --store DIR            embedded server's store (default ~/.cache/cloudgi)\n"
      "  --scene-id ID          scene id on the server (default: the file's stem)\n"
      "  --tag NAME             after the bake, record NAME -> its revision in\n"
      "                         OUT/.cloudgi/tags.json (for minpatch; re-tagging moves NAME)\n",
      SettingsUsage(), "  -h, --help             show this help\n");
}

std::string MinpatchUsage() {
  return absl::StrCat(
      "usage: cloudgi minpatch --from REV --to REV -o PATCH [--state OUT | --scene-id ID]\n"
      "                        [options]\n"
      "\n"
      "Bakes revision --to (incrementally, if the server has not yet) and writes into PATCH only\n"
      "what differs from the bake of --from: PATCH/lightmaps/<model>.exr for every model added\n"
      "or changed, PATCH/manifest_delta.json (added / changed / removed models with digests) and\n"
      "PATCH/summary.json. PATCH is replaced as a whole. REV is a revision (64 hex digits), a tag\n"
      "recorded by 'cloudgi bake --tag' in OUT, or HEAD (the scene's head). Pass the same bake\n"
      "settings as the bakes of both revisions.\n"
      "\n"
      "options:\n"
      "  --from REV, --to REV   the two revisions (required)\n"
      "  -o, --output DIR       the patch folder (required)\n"
      "  --state OUT            an output folder of 'cloudgi bake': its tags and scene id\n"
      "  --scene-id ID          scene id on the server (default: the one OUT last synced)\n"
      "  --server HOST:PORT     a cloudgi-server; default: an embedded server\n"
      "  --store DIR            embedded server's store (default ~/.cache/cloudgi)\n"
      "  --detailed-exitcode    exit 0 for an empty patch, ",
      kExitPatchNotEmpty, " for a non-empty one\n", SettingsUsage(),
      "  -h, --help             show this help\n");
}

absl::StatusOr<BakeCommand> ParseBakeArgs(const std::vector<std::string>& args,
                                          const std::string& default_store) {
  BakeCommand cmd;
  const auto apply = [&](const std::string& flag, const std::string& value) -> absl::Status {
    if (std::optional<absl::Status> st = ApplyOptionFlag(flag, value, cmd)) return *st;
    if (flag == "-o" || flag == "--output") {
      cmd.out_dir = value;
    } else if (flag == "--tag") {
      if (absl::Status st = ValidateTagName(value); !st.ok()) {
        return Usage(absl::StrCat("--tag: ", st.message()));
      }
      cmd.tag = value;
    } else {
      return Usage(absl::StrCat("unknown option '", flag, "'"));
    }
    return absl::OkStatus();
  };
  const auto positional = [&](const std::string& arg) -> absl::Status {
    if (!cmd.scene_path.empty()) {
      return Usage(absl::StrCat("unexpected argument '", arg, "' (one scene per run)"));
    }
    cmd.scene_path = arg;
    return absl::OkStatus();
  };
  RETURN_IF_ERROR(WalkArgs(args, {"--exact"}, cmd.help, apply, positional));
  if (cmd.help) return cmd;
  if (cmd.scene_path.empty()) return Usage("missing the scene file (SCENE.gltf or .glb)");
  if (cmd.out_dir.empty()) return Usage("missing -o OUT (the output folder)");
  if (cmd.scene_id.empty()) cmd.scene_id = std::filesystem::path(cmd.scene_path).stem().string();
  RETURN_IF_ERROR(FinishOptions(cmd, default_store));
  return cmd;
}

absl::StatusOr<MinpatchCommand> ParseMinpatchArgs(const std::vector<std::string>& args,
                                                  const std::string& default_store) {
  MinpatchCommand cmd;
  const auto apply = [&](const std::string& flag, const std::string& value) -> absl::Status {
    if (std::optional<absl::Status> st = ApplyOptionFlag(flag, value, cmd)) return *st;
    if (flag == "-o" || flag == "--output") {
      cmd.patch_dir = value;
    } else if (flag == "--from") {
      cmd.from = value;
    } else if (flag == "--to") {
      cmd.to = value;
    } else if (flag == "--state") {
      cmd.state_dir = value;
    } else if (flag == "--detailed-exitcode") {
      cmd.detailed_exitcode = true;
    } else {
      return Usage(absl::StrCat("unknown option '", flag, "'"));
    }
    return absl::OkStatus();
  };
  const auto positional = [](const std::string& arg) {
    return Usage(absl::StrCat("unexpected argument '", arg, "' (minpatch takes flags only)"));
  };
  RETURN_IF_ERROR(WalkArgs(args, {"--exact", "--detailed-exitcode"}, cmd.help, apply, positional));
  if (cmd.help) return cmd;
  RETURN_IF_ERROR(CheckRevisionArg("--from", cmd.from, !cmd.state_dir.empty()));
  RETURN_IF_ERROR(CheckRevisionArg("--to", cmd.to, !cmd.state_dir.empty()));
  if (cmd.patch_dir.empty()) return Usage("missing -o PATCH (the patch folder)");
  if (cmd.state_dir.empty() && cmd.scene_id.empty()) {
    return Usage("missing --scene-id ID (or --state OUT, whose last synced scene it takes)");
  }
  RETURN_IF_ERROR(FinishOptions(cmd, default_store));
  return cmd;
}

}  // namespace cloudgi
