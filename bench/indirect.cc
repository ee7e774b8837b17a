// bench_indirect: bakes the Cornell box (examples/cornell_box) with indirect light at several
// lightmap resolutions and prints one JSON document on stdout (progress goes to stderr).
//
// Each case runs in a fresh child process (this binary re-executed with --child), so the peak
// RSS it reports (getrusage ru_maxrss, the whole process incl. the in-process Vulkan driver) is
// that case's alone and no case warms caches for the next.
//
//   bench_indirect [--resolutions 32,64,128,256] [--bounces 3] [--indirect-scale F]
//                  [--supersample N] [--scene FILE.gltf] [--quick]
// --quick: resolutions 16,32 and 1 bounce (flags given explicitly still win): a smoke run.
//
// Stage times come from the bake's progress events, timed with steady_clock in the callback:
// an event starts its stage and the next event (of any stage) ends it. Per bounce the indirect
// stage reports "octree" right before the octree build and "gather" right before the gather;
// "surfel creation" is everything from the "shadows" event to the first "octree" event. In
// "stage_s" (as in bench_direct_lights) a key is the time from that stage's events to the next
// event: "setup" holds the shadow-map rendering (reported when done), "shadows" the surfel
// creation, and the last "gather" also the K-nearest grid build that follows the gather.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "bench/child_runner.h"
#include "common/gltf_import.h"
#include "common/image_io.h"
#include "server/bake/bake.h"

namespace cloudgi {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

constexpr double kTargetExponent = 1.2;  // issue 4: time ~ n log n, fitted exponent <= 1.2

struct Flags {
  std::vector<int> resolutions = {32, 64, 128, 256};
  int bounces = 3;
  float indirect_scale = BakeSettings::kDefaultIndirectResolutionScale;
  int supersample = BakeSettings::kDefaultSupersample;
  std::string scene = std::string(CLOUDGI_SOURCE_DIR) + "/examples/cornell_box/cornell_box.gltf";
  bool quick = false;
  bool child = false;  // internal: run exactly one case (resolutions[0]) and print its JSON
};

constexpr char kUsage[] =
    "usage: bench_indirect [--resolutions 32,64,128,256] [--bounces N] [--indirect-scale F] "
    "[--supersample N] [--scene FILE.gltf] [--quick]";

bool ParseResolutions(const std::string& text, std::vector<int>* out, std::string* error) {
  out->clear();
  for (absl::string_view part : absl::StrSplit(text, ',')) {
    int n = 0;
    if (!absl::SimpleAtoi(part, &n) || n < 4 || n > BakeSettings::kMaxSizeLimit) {
      *error = absl::StrCat("--resolutions wants a comma-separated list of lightmap sides in [4, ",
                            BakeSettings::kMaxSizeLimit, "], got '", text, "'");
      return false;
    }
    out->push_back(n);
  }
  return true;
}

bool ParseFlags(int argc, char** argv, Flags* f, std::string* error) {
  bool resolutions_set = false, bounces_set = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const bool has_value = i + 1 < argc;
    const std::string value = has_value ? argv[i + 1] : "";
    if (arg == "--quick") {
      f->quick = true;
    } else if (arg == "--child") {
      f->child = true;
    } else if (arg == "--resolutions" && has_value) {
      ++i;
      if (!ParseResolutions(value, &f->resolutions, error)) return false;
      resolutions_set = true;
    } else if (arg == "--bounces" && has_value) {
      ++i;
      if (!absl::SimpleAtoi(value, &f->bounces) || f->bounces < 0 || f->bounces > 16) {
        *error = "--bounces wants an integer in [0, 16], got '" + value + "'";
        return false;
      }
      bounces_set = true;
    } else if (arg == "--indirect-scale" && has_value) {
      ++i;
      if (!absl::SimpleAtof(value, &f->indirect_scale) || !(f->indirect_scale > 0) ||
          f->indirect_scale > 1) {
        *error = "--indirect-scale wants a fraction in (0, 1], got '" + value + "'";
        return false;
      }
    } else if (arg == "--supersample" && has_value) {
      ++i;
      if (!absl::SimpleAtoi(value, &f->supersample) || f->supersample < 1 || f->supersample > 8) {
        *error = "--supersample wants an integer in [1, 8], got '" + value + "'";
        return false;
      }
    } else if (arg == "--scene" && has_value) {
      f->scene = argv[++i];
    } else {
      *error = "unknown or incomplete flag '" + arg + "'; " + kUsage;
      return false;
    }
  }
  if (f->quick && !resolutions_set) f->resolutions = {16, 32};
  if (f->quick && !bounces_set) f->bounces = 1;
  return true;
}

// The glTF import as a BakeInput (as tests/bake/indirect_test.cc does), plus decoded textures.
absl::StatusOr<BakeInput> LoadScene(const Flags& f, int resolution) {
  absl::StatusOr<ImportedScene> imported = ImportGltf(f.scene);
  if (!imported.ok()) return imported.status();
  BakeInput in;
  in.scene = std::move(imported->scene);
  in.meshes = std::move(imported->meshes);
  for (const auto& [id, m] : in.scene.materials) {
    for (const Digest* d : {&m.base_color_texture, &m.emissive_texture}) {
      if (d->empty() || in.textures.count(d->hash)) continue;
      auto blob = imported->blobs.find(d->hash);
      if (blob == imported->blobs.end()) {
        return absl::NotFoundError(
            absl::StrCat(f.scene, ": material '", id, "' texture ", d->hash, " has no blob"));
      }
      absl::StatusOr<Image8> image =
          DecodeTexture(blob->second, absl::StrCat(f.scene, ": material '", id, "' texture"));
      if (!image.ok()) return image.status();
      in.textures[d->hash] = std::move(*image);
    }
  }
  in.settings.resolution = resolution;
  in.settings.bounces = f.bounces;
  in.settings.indirect_resolution_scale = f.indirect_scale;
  in.settings.supersample = f.supersample;
  return in;
}

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

struct Event {
  std::string stage, message;
  Clock::time_point at;
};

// Turns the progress events of one bake (ending at `end`) into stage times on `j`.
void AddStageTimes(const std::vector<Event>& events, Clock::time_point start, Clock::time_point end,
                   json& j) {
  std::map<std::string, double> stage_s;  // wall seconds between progress reports, per stage
  json octree = json::array(), gather = json::array();
  double octree_sum = 0, gather_sum = 0, creation = 0;
  int64_t surfels = 0;
  bool after_shadows = false, seen_octree = false;
  stage_s["validate"] = events.empty() ? Seconds(start, end) : Seconds(start, events[0].at);
  for (size_t i = 0; i < events.size(); ++i) {
    const Event& e = events[i];
    const double s = Seconds(e.at, i + 1 < events.size() ? events[i + 1].at : end);
    stage_s[e.stage] += s;
    if (e.stage == "octree") {
      seen_octree = true;
      octree.push_back(s);
      octree_sum += s;
      // "bounce k of N: S surfels"
      const size_t colon = e.message.find(": ");
      const std::string rest = colon == std::string::npos ? "" : e.message.substr(colon + 2);
      int64_t n = 0;
      if (absl::SimpleAtoi(rest.substr(0, rest.find(' ')), &n)) surfels = n;
    } else if (e.stage == "gather") {
      gather.push_back(s);
      gather_sum += s;
    } else if (e.stage == "shadows") {
      after_shadows = true;
    }
    if (after_shadows && !seen_octree) creation += s;
  }
  j["surfels"] = surfels;
  j["octree_s"] = octree;
  j["octree_s_total"] = octree_sum;
  j["gather_s"] = gather;
  j["gather_s_total"] = gather_sum;
  j["surfel_creation_s"] = seen_octree ? json(creation) : json(nullptr);
  j["stage_s"] = stage_s;
}

// One case, in this process. Prints one JSON object; returns the exit code.
int RunCase(const Flags& f) {
  const int resolution = f.resolutions[0];
  json j{{"resolution", resolution}};
  const Clock::time_point t0 = Clock::now();
  absl::StatusOr<BakeInput> input = LoadScene(f, resolution);
  if (!input.ok()) {
    j["error"] = input.status().ToString();
    std::printf("%s\n", j.dump().c_str());
    return 1;
  }
  const Clock::time_point t1 = Clock::now();
  std::vector<Event> events;
  std::string device;
  absl::StatusOr<BakeOutput> out = Bake(*input, [&](const BakeProgress& p) {
    events.push_back({p.stage, p.message, Clock::now()});
    const std::string prefix = "Vulkan device: ";
    if (p.stage == "setup" && p.message.rfind(prefix, 0) == 0)
      device = p.message.substr(prefix.size());
  });
  const Clock::time_point t2 = Clock::now();
  j["models"] = input->scene.models.size();
  j["bounces"] = f.bounces;
  j["import_s"] = Seconds(t0, t1);
  j["vulkan_device"] = device;
  j = bench::WithUsage(std::move(j));
  if (!out.ok()) {
    j["error"] = out.status().ToString();
    std::printf("%s\n", j.dump().c_str());
    return 1;
  }
  const double wall = Seconds(t1, t2);
  j["lightmap_size"] = out->lightmaps.empty() ? 0 : out->lightmaps[0].width;
  j["texels"] = out->texels;
  AddStageTimes(events, t1, t2, j);
  j["wall_s"] = wall;
  j["texels_per_s"] = wall > 0 ? static_cast<double>(out->texels) / wall : 0.0;
  j["warnings"] = out->warnings.size();
  if (!out->warnings.empty())
    j["first_warning"] = out->warnings[0].entity_id + ": " + out->warnings[0].message;
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

// Re-executes this binary for one case and returns the JSON it printed (or an error object).
json RunChild(const Flags& f, int resolution) {
  return bench::RunChild(
      {"--child", "--resolutions", std::to_string(resolution), "--bounces",
       std::to_string(f.bounces), "--indirect-scale", absl::StrCat(f.indirect_scale),
       "--supersample", std::to_string(f.supersample), "--scene", f.scene},
      {{"resolution", resolution}});
}

// Least-squares slope of log(y) against log(x) over the pairs with x, y > 0; null when fewer
// than two distinct x remain.
json LogLogSlope(const std::vector<std::pair<double, double>>& xy) {
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (const auto& [x, y] : xy) {
    if (!(x > 0) || !(y > 0)) continue;
    const double lx = std::log(x), ly = std::log(y);
    n += 1, sx += lx, sy += ly, sxx += lx * lx, sxy += lx * ly;
  }
  const double denom = n * sxx - sx * sx;
  if (n < 2 || !(std::abs(denom) > 1e-12)) return nullptr;
  return (n * sxy - sx * sy) / denom;
}

json Fit(const json& cases) {
  std::vector<std::pair<double, double>> total, gather, indirect;
  for (const json& c : cases) {
    if (c.contains("error") || !c.contains("surfels")) continue;
    const double s = c["surfels"].get<double>();
    if (!(s > 0)) continue;  // no indirect stage ran (0 bounces, black sky)
    total.push_back({s, c["wall_s"].get<double>()});
    gather.push_back({s, c["gather_s_total"].get<double>()});
    indirect.push_back({s, c["gather_s_total"].get<double>() + c["octree_s_total"].get<double>()});
  }
  return {{"x", "surfels"},
          {"cases_used", total.size()},
          {"exponent_total", LogLogSlope(total)},
          {"exponent_gather", LogLogSlope(gather)},
          // Without the fixed costs (Vulkan setup, shadow maps) that flatten exponent_total.
          {"exponent_octree_plus_gather", LogLogSlope(indirect)},
          {"target_exponent", kTargetExponent}};
}

int Main(int argc, char** argv) {
  Flags f;
  std::string error;
  if (!ParseFlags(argc, argv, &f, &error)) {
    std::fprintf(stderr, "bench_indirect: %s\n", error.c_str());
    return 2;
  }
  if (f.child) return RunCase(f);

  json doc = bench::DocumentHead("indirect", CLOUDGI_BAKER_VERSION, "bench_indirect", argc, argv);
  doc["scene"] = {{"path", f.scene},
                  {"bounces", f.bounces},
                  {"indirect_resolution_scale", f.indirect_scale},
                  {"supersample", f.supersample},
                  {"quick", f.quick}};
  json cases = json::array();
  bool ok = true;
  for (int resolution : f.resolutions) {
    std::fprintf(stderr, "bench_indirect: %d^2 per model, %d bounces ...\n", resolution, f.bounces);
    json c = RunChild(f, resolution);
    if (c.contains("error")) {
      ok = false;
      std::fprintf(stderr, "bench_indirect: %s\n", c["error"].get<std::string>().c_str());
    } else {
      std::fprintf(stderr, "bench_indirect:   %lld surfels, %.2f s\n",
                   static_cast<long long>(c["surfels"].get<int64_t>()), c["wall_s"].get<double>());
    }
    if (c.contains("vulkan_device")) doc["machine"]["vulkan_device"] = c["vulkan_device"];
    cases.push_back(std::move(c));
  }
  doc["fit"] = Fit(cases);
  doc["cases"] = std::move(cases);
  std::printf("%s\n", doc.dump(2).c_str());
  return ok ? 0 : 1;
}

}  // namespace
}  // namespace cloudgi

int main(int argc, char** argv) { return cloudgi::Main(argc, argv); }
