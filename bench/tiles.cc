// bench_tiles: bakes the procedural city (examples/city) at several world sizes with the tiled
// bake (issue 5) and prints one JSON document on stdout (progress goes to stderr).
//
// Each case runs in a fresh child process (this binary re-executed with --child), so the peak
// RSS it reports (getrusage ru_maxrss, the whole process incl. the in-process Vulkan driver) is
// that case's alone and no case warms caches for the next. With two or more sides the smallest
// is baked first, again before each larger side that does not follow it at once, and after the
// last; its "per_texel_us" is the median of its runs ("per_texel_us_runs", "wall_s_runs"), and
// the summary's ratio uses that median.
//
//   bench_tiles [--sides 245,500,1000] [--density D] [--min-size N] [--bounces N]
//               [--supersample N] [--tile-size M] [--margin M] [--memory-budget MiB]
//               [--meshes memory|store] [--sun-maps disk|baker] [--rss-trace] [--quick]
// Defaults: 0.5 texels/m, min_size 4, 1 bounce, 2x2 super-sampling, 128 m tiles with a 32 m
// margin, a 4096 MiB budget: 2.1 M lightmap texels at 1 km^2, ~5 min on 2 lavapipe cores
// (docs/benchmarks.md says why). --tile-size 0 lets
// the baker choose (untiled when the bake fits the budget), --margin 0 is the baker's margin,
// --memory-budget 0 the baker's default.
// --meshes memory (the default): the bake's input holds every mesh, as a worker's does for a scene
// whose meshes are under --stream-meshes-above-mb (the city's are 3 MiB at 1 km^2); store: this
// process writes them into a content store and the scene into a worker job file, and the child
// loads the job as cloudgi-worker does with a larger scene: the bake reads the meshes from the
// store as it needs them (server/bake/mesh_source.h).
// --sun-maps disk (the default): every tiled case keeps its sun maps in the bake's temporary
// file, so that the worlds compare like for like; baker: the baker's own rule, which keeps a
// tiled bake's sun maps under 64 MiB in memory (the 245 m city's 16 MiB: its peak RSS is then
// ~16 MiB higher and the summary's RSS growth that much lower; docs/benchmarks.md).
// --rss-trace: at every progress event of the bake, a line on stderr with the resident memory
// then and the peak since the event before (VmHWM, reset there through /proc/self/clear_refs),
// so each stage's own peak shows: "bench_tiles: rss <stage> [tile N]: <now> MiB, peak <p> MiB
// in <previous stage>". The JSON's peaks are the largest of those.
// --quick: one 60 m city at 1 texel/m, 16 m tiles, 1 bounce, no super-sampling (flags given
// explicitly still win): a smoke run of a few seconds.
//
// The child bakes as a worker does: each lightmap goes to BakeInput::lightmap_sink as the bake
// finishes it (the case keeps "lightmaps_fingerprint", an order-independent sum over every
// (model, digest) pair), and the record entry by entry to BakeInput::record_sink ("record_mib":
// its encoded size), so neither is held whole. The peak RSS is split
// at the "seams" event: "peak_rss_before_seams_mib" (the tiles') and "peak_rss_seams_mib" (the
// end's), from VmHWM, reset there through /proc/self/clear_refs.
//
// Stage times come from the bake's progress events, timed with steady_clock in the callback.
// In "stage_s" (as in bench_direct_lights and bench_indirect) a key is the wall time from that
// stage's events to the next event of any stage; in a tiled bake the "octree", "gather" and
// "interpolate" events before the first "tile" event are the coarse whole-scene cloud's and are
// counted as "coarse_octree", "coarse_gather", "coarse_interpolate". The derived phases:
//   before_setup_s  validation, UV overlap check, plan, Vulkan device (start to "setup")
//   shadow_maps_s   passes, shadow casters, point/spot maps and sun caches ("plan" to "shadows")
//   coarse_cloud_s  the coarse cloud's surfels and bounces ("shadows" to the first "tile")
//   tiles_s         every tile: fine surfels, bounces, gathers and its models' bakes (first
//                   "tile" to the end), with tile_s_max and tile_s_mean per tile
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "bench/child_runner.h"
#include "bench/rss_stages.h"
#include "bench/stage_clock.h"
#include "bench/temp_dir.h"
#include "bench/tiles_summary.h"
#include "bench/worker_job.h"
#include "common/digest.h"
#include "common/lightmap.h"
#include "common/status_macros.h"
#include "examples/city/city.h"
#include "server/bake/bake.h"
#include "server/bake/bake_record.h"
#include "server/service/convert.h"
#include "server/store/cas.h"
#include "server/worker/worker.h"

namespace cloudgi {
namespace {

using bench::Clock;
using bench::Seconds;
using bench::StageClock;
using nlohmann::json;

// Issue 5's aims.

constexpr double kMiB = 1024.0 * 1024.0;

struct Flags {
  std::vector<float> sides = {245.0f, 500.0f, 1000.0f};
  float density = 0.5f;  // texels/m
  int min_size = 4;      // so the poles and trees do not dominate the texel count
  int bounces = 1;
  int supersample = 2;
  float tile_size = 128.0f;  // m; 0 = the baker's choice
  // m; 0 = the baker's default (4 coarse spacings: 64 m at 0.5 texels/m, half the tile: the
  // 245 m world would sit inside one tile's margin and measure nothing of the margin's cost).
  float margin = 32.0f;
  int64_t memory_budget_mib = 4096;  // 0 = the baker's default
  bool meshes_in_store = false;      // --meshes memory|store
  bool sun_on_disk = true;           // --sun-maps disk|baker
  bool quick = false;
  bool rss_trace = false;
  bool child = false;               // internal: run exactly one case (sides[0]) and print its JSON
  std::string job_file, store_dir;  // internal: the child's job and store (--meshes store)
};

// Why the bench's tiles are fixed rather than the baker's choice by default: the automatic plan
// bakes a world untiled whenever it fits the budget, and under 4 GiB every world here does
// (1 km^2 at 0.5 texels/m: ~930 MiB estimated), so it would not measure the tiled bake at all.
// Goes into the JSON's settings.tiling.
std::string TilingChoice(const Flags& f) {
  const std::string margin = f.margin > 0
                                 ? absl::StrCat("tile_margin ", f.margin, " m")
                                 : std::string(
                                       "tile_margin 0 = the baker's default (DefaultTileMargin), "
                                       "resolved per case in the case's tile_margin");
  if (!(f.tile_size > 0))
    return "tile_size 0 = the baker's choice (untiled when it fits); " + margin;
  return absl::StrCat("tile_size ", f.tile_size,
                      " m forced for every world (not the baker's choice: the automatic plan "
                      "bakes a world untiled when it fits the budget, so it would not measure "
                      "the tiled bake or compare like with like); ",
                      margin);
}

constexpr char kUsage[] =
    "usage: bench_tiles [--sides 245,500,1000] [--density D] [--min-size N] [--bounces N] "
    "[--supersample N] [--tile-size M] [--margin M] [--memory-budget MiB] "
    "[--meshes memory|store] [--sun-maps disk|baker] [--rss-trace] [--quick]";

bool ParseSides(const std::string& text, std::vector<float>* out, std::string* error) {
  out->clear();
  for (absl::string_view part : absl::StrSplit(text, ',')) {
    float side = 0;
    if (!absl::SimpleAtof(part, &side) || !(side >= CityWorldOptions::kMinSide) ||
        !(side <= CityWorldOptions::kMaxSide)) {
      *error = absl::StrCat("--sides wants a comma-separated list of world sides in [",
                            CityWorldOptions::kMinSide, ", ", CityWorldOptions::kMaxSide,
                            "] m, got '", text, "'");
      return false;
    }
    out->push_back(side);
  }
  return true;
}

bool ParseFlags(int argc, char** argv, Flags* f, std::string* error) {
  bool sides_set = false, density_set = false, bounces_set = false, supersample_set = false,
       tile_set = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const bool has_value = i + 1 < argc;
    const std::string value = has_value ? argv[i + 1] : "";
    auto bad = [&](const std::string& wants) {
      *error = absl::StrCat(arg, " wants ", wants, ", got '", value, "'");
      return false;
    };
    if (arg == "--quick") {
      f->quick = true;
    } else if (arg == "--rss-trace") {
      f->rss_trace = true;
    } else if (arg == "--child") {
      f->child = true;
    } else if (!has_value) {
      *error = "unknown or incomplete flag '" + arg + "'; " + kUsage;
      return false;
    } else if (arg == "--sides") {
      ++i;
      if (!ParseSides(value, &f->sides, error)) return false;
      sides_set = true;
    } else if (arg == "--density") {
      ++i;
      if (!absl::SimpleAtof(value, &f->density) || !(f->density > 0) || f->density > 1024)
        return bad("texels per metre in (0, 1024]");
      density_set = true;
    } else if (arg == "--min-size") {
      ++i;
      if (!absl::SimpleAtoi(value, &f->min_size) || f->min_size < 1 ||
          f->min_size > BakeSettings::kDefaultMaxSize)
        return bad(absl::StrCat("a lightmap side in [1, ", BakeSettings::kDefaultMaxSize, "]"));
    } else if (arg == "--bounces") {
      ++i;
      if (!absl::SimpleAtoi(value, &f->bounces) || f->bounces < 0 || f->bounces > 16)
        return bad("an integer in [0, 16]");
      bounces_set = true;
    } else if (arg == "--supersample") {
      ++i;
      if (!absl::SimpleAtoi(value, &f->supersample) || f->supersample < 1 || f->supersample > 8)
        return bad("an integer in [1, 8]");
      supersample_set = true;
    } else if (arg == "--tile-size") {
      ++i;
      if (!absl::SimpleAtof(value, &f->tile_size) || !(f->tile_size >= 0) || f->tile_size > 1e6)
        return bad("metres in [0, 1e6] (0 = the baker's choice)");
      tile_set = true;
    } else if (arg == "--margin") {
      ++i;
      if (!absl::SimpleAtof(value, &f->margin) || !(f->margin >= 0) || f->margin > 1e6)
        return bad("metres in [0, 1e6] (0 = the baker's default)");
    } else if (arg == "--meshes") {
      ++i;
      if (value != "store" && value != "memory") return bad("memory or store");
      f->meshes_in_store = value == "store";
    } else if (arg == "--sun-maps") {
      ++i;
      if (value != "disk" && value != "baker") return bad("disk or baker");
      f->sun_on_disk = value == "disk";
    } else if (arg == "--job" || arg == "--store") {  // internal: the child's job (--meshes store)
      ++i;
      (arg == "--job" ? f->job_file : f->store_dir) = value;
    } else if (arg == "--memory-budget") {
      ++i;
      if (!absl::SimpleAtoi(value, &f->memory_budget_mib) || f->memory_budget_mib < 0 ||
          f->memory_budget_mib > (int64_t{1} << 30))
        return bad("MiB, 0 or more (0 = the baker's default)");
    } else {
      *error = "unknown or incomplete flag '" + arg + "'; " + kUsage;
      return false;
    }
  }
  if (f->quick && !sides_set) f->sides = {60.0f};
  if (f->quick && !density_set) f->density = 1.0f;
  if (f->quick && !bounces_set) f->bounces = 1;
  if (f->quick && !supersample_set) f->supersample = 1;
  if (f->quick && !tile_set) f->tile_size = 16.0f;
  if (f->sides.empty()) {
    *error = "--sides is empty";
    return false;
  }
  return true;
}

// The city of one case with the bench's settings.
absl::StatusOr<BakeInput> MakeCase(const Flags& f, float side) {
  CityWorldOptions o;
  o.side_m = side;
  o.texel_density = f.density;
  absl::StatusOr<BakeInput> in = MakeCity(o);
  if (!in.ok()) return in.status();
  BakeSettings& s = in->settings;
  s.texel_density = f.density;
  s.min_size = f.min_size;
  s.bounces = f.bounces;
  s.supersample = f.supersample;
  s.tile_size = f.tile_size;
  s.tile_margin = f.margin;
  s.memory_budget_bytes = f.memory_budget_mib * (int64_t{1} << 20);
  return in;
}

// One case, in this process. Prints one JSON object; returns the exit code.
int RunCase(const Flags& f) {
  const float side = f.sides[0];
  const double area = static_cast<double>(side) * side;
  json j{{"side_m", side}, {"area_m2", area}};
  const Clock::time_point t0 = Clock::now();
  std::unique_ptr<Cas> cas;
  std::unique_ptr<MeshSource> store;  // --meshes store: the job's meshes
  absl::StatusOr<BakeInput> input =
      f.job_file.empty() ? MakeCase(f, side)
                         : bench::LoadWorkerJob(f.job_file, f.store_dir, &cas, &store);
  if (!input.ok()) {
    j["error"] = input.status().ToString();
    std::printf("%s\n", j.dump().c_str());
    return 1;
  }
  // Bake-internal, so not in a job file: set here for both kinds of input.
  if (f.sun_on_disk) input->settings.sun_resident_bytes = -1;
  const double input_heap = bench::LiveHeapMib();
  const Clock::time_point t1 = Clock::now();
  const double cpu1 = bench::ProcessCpuSeconds();
  const double steal1 = bench::MachineStealSeconds();
  StageClock stages(t1);
  std::string device;
  // The lightmaps go where a worker's go, one by one as the bake finishes them (it would write
  // each into the CAS), so the case measures the memory a worker's bake takes; what is kept of
  // them is an order-independent fingerprint of every (model, digest) pair.
  int64_t lightmaps = 0;
  uint64_t fingerprint = 0;
  input->lightmap_sink = [&](Lightmap lm) {
    const std::string pair = DigestOf(lm.model_id + "\n" + LightmapDigest(lm).hash).hash;
    uint64_t v = 0;
    if (!absl::SimpleHexAtoi(pair.substr(0, 16), &v)) return absl::InternalError("bad digest");
    fingerprint += v;
    ++lightmaps;
    return absl::OkStatus();
  };
  // The record too, entry by entry, as a worker writes it into the CAS: only its size is kept.
  int64_t record_bytes = 0;
  input->record_sink = [&](const std::string& id, RecordedModel entry) {
    record_bytes += static_cast<int64_t>(EncodeBakeRecordEntry(id, entry).size());
    return absl::OkStatus();
  };
  // The peak before the seams (the tiles') and the seams' own: a world's lightmaps meet there.
  // With --rss-trace, each stage's own peak too, and what is resident at the setup, after the
  // shadow maps, at a tile's start and at each octree and gather.
  bench::RssStages rss("bench_tiles", "seams", "tile", f.rss_trace,
                       {"setup", "shadows", "tile", "octree", "gather"});
  int tile = 0;
  absl::StatusOr<BakeOutput> out = Bake(*input, [&](const BakeProgress& p) {
    stages.Add(p.stage, Clock::now());
    if (p.stage == "tile") ++tile;
    rss.Event(p.stage, tile);
    const std::string prefix = "Vulkan device: ";
    if (p.stage == "setup" && p.message.rfind(prefix, 0) == 0)
      device = p.message.substr(prefix.size());
    if (p.stage == "plan" || p.stage == "tile")
      std::fprintf(stderr, "bench_tiles:   %s: %s\n", p.stage.c_str(), p.message.c_str());
  });
  const Clock::time_point t2 = Clock::now();
  const double cpu = bench::ProcessCpuSeconds() - cpu1;
  const double steal2 = bench::MachineStealSeconds();
  rss.Finish();
  const double peak_before_seams = rss.before(), peak_seams = rss.after();
  j["models"] = input->scene.models.size();
  j["lights"] = input->scene.lights.size();
  j["city_build_s"] = Seconds(t0, t1);
  j["vulkan_device"] = device;
  j = bench::WithUsage(std::move(j));
  j["peak_rss_mib"] = std::max({j["peak_rss_mib"].get<double>(), peak_before_seams, peak_seams});
  j["peak_rss_before_seams_mib"] = peak_before_seams >= 0 ? json(peak_before_seams) : json(nullptr);
  j["peak_rss_seams_mib"] = peak_seams >= 0 ? json(peak_seams) : json(nullptr);
  if (!out.ok()) {
    j["error"] = out.status().ToString();
    std::printf("%s\n", j.dump().c_str());
    return 1;
  }
  const double wall = Seconds(t1, t2);
  const BakePlanSummary& plan = out->plan;
  j["texels"] = out->texels;
  j["lightmaps"] = lightmaps;
  j["lightmaps_fingerprint"] = absl::StrCat(absl::Hex(fingerprint, absl::kZeroPad16));
  j["record_mib"] = static_cast<double>(record_bytes) / kMiB;
  j["tiled"] = plan.tiled;
  j["tiles"] = plan.tiles;
  j["tile_size"] = plan.tile_size;
  j["tile_margin"] = plan.tile_margin;
  j["sun_on_disk"] = plan.sun_on_disk;
  j["wall_s"] = wall;
  j["texels_per_s"] = wall > 0 ? static_cast<double>(out->texels) / wall : 0.0;
  j["per_texel_us"] = out->texels > 0 ? wall * 1e6 / static_cast<double>(out->texels) : 0.0;
  j["bake_cpu_s"] = cpu;
  j["per_texel_cpu_us"] = out->texels > 0 ? cpu * 1e6 / static_cast<double>(out->texels) : 0.0;
  // The share of the machine's CPU time the hypervisor took during the bake (null if unknown).
  const long cpus = sysconf(_SC_NPROCESSORS_ONLN);
  j["steal_share"] = steal1 >= 0 && steal2 >= 0 && wall > 0 && cpus > 0
                         ? json((steal2 - steal1) / (wall * static_cast<double>(cpus)))
                         : json(nullptr);
  j["memory_budget_mib"] = static_cast<double>(plan.memory_budget) / kMiB;
  j["estimated_peak_mib"] = static_cast<double>(plan.estimated_peak) / kMiB;
  j["estimate"] = plan.estimate;
  j["coarse_surfels"] = plan.coarse_surfels;
  j["coarse_cloud_bytes"] = plan.coarse_cloud_bytes;
  j["coarse_cloud_mib"] = static_cast<double>(plan.coarse_cloud_bytes) / kMiB;
  j["coarse_bytes_per_m2"] = static_cast<double>(plan.coarse_cloud_bytes) / area;
  j["shadow_maps_rendered"] = plan.shadow_renders;
  j["shadow_maps_peak_mib"] = static_cast<double>(plan.shadow_peak_bytes) / kMiB;
  j["seam_held_lightmaps"] = plan.seam_held_lightmaps;
  j["seam_held_mib"] = static_cast<double>(plan.seam_held_bytes) / kMiB;
  j["meshes"] = store ? "store" : "memory";  // store: the job's meshes left in the store
  if (store) {
    int64_t blobs = 0;
    std::set<std::string> seen;
    for (const auto& [id, model] : input->scene.models) {
      if (seen.insert(model.mesh.hash).second) blobs += model.mesh.size;
    }
    j["mesh_blob_mib"] = static_cast<double>(blobs) / kMiB;
    j["mesh_cache_mib"] = static_cast<double>(store->cache_bytes()) / kMiB;
    j["mesh_loads"] = store->loads();
  } else {
    j["mesh_blob_mib"] = j["mesh_cache_mib"] = j["mesh_loads"] = nullptr;
  }
  stages.Finish(plan.tiled, t2, j);
  // What the bake holds between its tiles, apart from its input (docs/benchmarks.md).
  j["input_heap_mib"] = input_heap;
  rss.TileFigures(&j);
  j["warnings"] = out->warnings.size();
  if (!out->warnings.empty())
    j["first_warning"] = out->warnings[0].entity_id + ": " + out->warnings[0].message;
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

// Re-executes this binary for one case and returns the JSON it printed (or an error object).
json RunChild(const Flags& f, float side) {
  const json base{{"side_m", side}, {"area_m2", static_cast<double>(side) * side}};
  std::vector<std::string> args = {"--child", "--sides", absl::StrCat(side)};
  const std::pair<const char*, std::string> flags[] = {
      {"--density", absl::StrCat(f.density)},
      {"--min-size", std::to_string(f.min_size)},
      {"--bounces", std::to_string(f.bounces)},
      {"--supersample", std::to_string(f.supersample)},
      {"--tile-size", absl::StrCat(f.tile_size)},
      {"--margin", absl::StrCat(f.margin)},
      {"--memory-budget", std::to_string(f.memory_budget_mib)},
      {"--sun-maps", f.sun_on_disk ? "disk" : "baker"}};
  for (const auto& [flag, value] : flags) args.insert(args.end(), {flag, value});
  if (f.rss_trace) args.push_back("--rss-trace");
  if (!f.meshes_in_store) return bench::RunChild(args, base);
  absl::StatusOr<bench::TempDir> dir = [&]() -> absl::StatusOr<bench::TempDir> {
    ASSIGN_OR_RETURN(const BakeInput input, MakeCase(f, side));  // freed before the child bakes
    return bench::WriteWorkerJob(input);
  }();
  if (!dir.ok()) {
    json c = base;
    c["error"] = dir.status().ToString();
    return c;
  }
  args.insert(args.end(), {"--job", dir->Sub("job"), "--store", dir->Sub("store")});
  return bench::RunChild(args, base);
}

int Main(int argc, char** argv) {
  Flags f;
  std::string error;
  if (!ParseFlags(argc, argv, &f, &error)) {
    std::fprintf(stderr, "bench_tiles: %s\n", error.c_str());
    return 2;
  }
  if (f.child) return RunCase(f);

  json doc = bench::DocumentHead("tiles", CLOUDGI_BAKER_VERSION, "bench_tiles", argc, argv);
  doc["settings"] = {{"scene", "examples/city MakeCity, default seed"},
                     {"texel_density", f.density},
                     {"min_size", f.min_size},
                     {"bounces", f.bounces},
                     {"supersample", f.supersample},
                     {"tile_size", f.tile_size},
                     {"tile_margin", f.margin},
                     {"memory_budget_mib", f.memory_budget_mib},
                     {"meshes", f.meshes_in_store ? "store" : "memory"},
                     {"sun_maps", f.sun_on_disk ? "disk (every tiled case)" : "the baker's rule"},
                     {"tiling", TilingChoice(f)},
                     {"quick", f.quick}};
  bool ok = true;
  const auto run = [&](float side) {
    std::fprintf(stderr, "bench_tiles: %g m x %g m city, %g texels/m, %d bounces ...\n", side, side,
                 f.density, f.bounces);
    json c = RunChild(f, side);
    if (c.contains("error")) {
      ok = false;
      std::fprintf(stderr, "bench_tiles: %s\n", c["error"].get<std::string>().c_str());
    } else {
      std::fprintf(stderr,
                   "bench_tiles:   %lld texels in %d tiles, %.2f s (%.2f us/texel, CPU %.2f "
                   "us/texel), peak RSS %.0f MiB (estimated %.0f)\n",
                   static_cast<long long>(c["texels"].get<int64_t>()), c["tiles"].get<int>(),
                   c["wall_s"].get<double>(), c["per_texel_us"].get<double>(),
                   c["per_texel_cpu_us"].get<double>(), c["peak_rss_mib"].get<double>(),
                   c["estimated_peak_mib"].get<double>());
    }
    if (c.contains("vulkan_device")) doc["machine"]["vulkan_device"] = c["vulkan_device"];
    return c;
  };
  // The smallest world bakes for seconds, the largest for minutes, and the machine's speed
  // drifts by ±15 % within minutes (docs/benchmarks.md): the smallest is baked first, again
  // before each larger world that does not follow it at once, and after the last, and its
  // per-texel cost is the median of its runs (all kept), so that its runs span the others'.
  const size_t n = f.sides.size();
  size_t lo = 0;
  for (size_t i = 1; i < n; ++i) {
    if (f.sides[i] < f.sides[lo]) lo = i;
  }
  std::vector<json> results(n);
  std::vector<json> small = {run(f.sides[lo])};
  bool after_small = true;
  for (size_t i = 0; i < n; ++i) {
    if (i == lo) continue;
    if (!after_small) small.push_back(run(f.sides[lo]));
    results[i] = run(f.sides[i]);
    after_small = false;
  }
  if (n >= 2) small.push_back(run(f.sides[lo]));
  results[lo] = small[0];
  if (n >= 2 && !results[lo].contains("error")) {
    json& c = results[lo];
    // Each figure the median of its own runs.
    for (const char* key : {"per_texel_us", "per_texel_cpu_us", "wall_s"}) {
      std::vector<double> values;
      json runs = json::array();
      for (const json& r : small) {
        if (r.contains("error")) continue;
        values.push_back(r[key].get<double>());
        runs.push_back(r[key]);
      }
      c[absl::StrCat(key, "_runs")] = runs;
      if (std::string(key) == "wall_s") continue;  // the first run's, as its other figures
      std::sort(values.begin(), values.end());
      const size_t m = values.size() / 2;
      c[key] = values.size() % 2 ? values[m] : 0.5 * (values[m - 1] + values[m]);
    }
  }
  json cases = json::array();
  for (json& c : results) cases.push_back(std::move(c));
  doc["summary"] = bench::TilesSummary(cases);
  doc["cases"] = std::move(cases);
  std::printf("%s\n", doc.dump(2).c_str());
  return ok ? 0 : 1;
}

}  // namespace
}  // namespace cloudgi

int main(int argc, char** argv) { return cloudgi::Main(argc, argv); }
