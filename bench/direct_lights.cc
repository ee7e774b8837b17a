// bench_direct_lights: bakes the procedural city (bench/city_scene.h) with 1, 10 and 100 point
// lights plus a sun and prints one JSON document on stdout (progress goes to stderr).
//
// Each case runs in a fresh child process (this binary re-executed with --child), so the peak
// RSS it reports (getrusage ru_maxrss, the whole process incl. the in-process Vulkan driver) is
// that case's alone and no case warms caches for the next.
//
//   bench_direct_lights [--lights 1,10,100] [--density N] [--supersample N] [--repeat N]
//                       [--quick]
// --repeat N bakes every case N times (each in its own child) and reports the median wall time
// (and the minimum): the machine may be shared.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "bench/child_runner.h"
#include "bench/city_scene.h"
#include "server/bake/bake.h"

namespace cloudgi {
namespace {

using nlohmann::json;

struct Flags {
  std::vector<int> lights = {1, 10, 100};
  float density = 0;  // 0 = the scene's default
  int supersample = 0;
  bool quick = false;
  int repeat = 1;
  bool child = false;  // internal: run exactly one case (lights[0]) and print its JSON
};

bool ParseFlags(int argc, char** argv, Flags* f, std::string* error) {
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const bool has_value = i + 1 < argc;
    if (arg == "--quick") {
      f->quick = true;
    } else if (arg == "--child") {
      f->child = true;
    } else if (arg == "--lights" && has_value) {
      f->lights.clear();
      for (absl::string_view part : absl::StrSplit(argv[++i], ',')) {
        int n = 0;
        if (!absl::SimpleAtoi(part, &n) || n < 0 || n > 100000) {
          *error = "--lights wants a comma-separated list of counts in [0, 100000], got '" +
                   std::string(argv[i]) + "'";
          return false;
        }
        f->lights.push_back(n);
      }
    } else if (arg == "--density" && has_value) {
      if (!absl::SimpleAtof(argv[++i], &f->density) || !(f->density > 0) || f->density > 1024) {
        *error =
            "--density wants texels per metre in (0, 1024], got '" + std::string(argv[i]) + "'";
        return false;
      }
    } else if (arg == "--repeat" && has_value) {
      if (!absl::SimpleAtoi(argv[++i], &f->repeat) || f->repeat < 1 || f->repeat > 100) {
        *error = "--repeat wants an integer in [1, 100], got '" + std::string(argv[i]) + "'";
        return false;
      }
    } else if (arg == "--supersample" && has_value) {
      if (!absl::SimpleAtoi(argv[++i], &f->supersample) || f->supersample < 1 ||
          f->supersample > 8) {
        *error = "--supersample wants an integer in [1, 8], got '" + std::string(argv[i]) + "'";
        return false;
      }
    } else {
      *error = "unknown or incomplete flag '" + arg +
               "'; usage: bench_direct_lights [--lights 1,10,100] [--density N] "
               "[--supersample N] [--repeat N] [--quick]";
      return false;
    }
  }
  if (f->lights.empty()) {
    *error = "--lights is empty";
    return false;
  }
  return true;
}

CityOptions OptionsFor(const Flags& f, int lights) {
  CityOptions o = f.quick ? CityOptions::Quick() : CityOptions::Default();
  o.point_lights = lights;
  if (f.density > 0) o.texel_density = f.density;
  if (f.supersample > 0) o.supersample = f.supersample;
  return o;
}

// Mean number of lights (sun included) whose range reaches each model's world bounds: what the
// per-model light culling leaves for the shader to loop over.
double MeanLightsPerModel(const BakeInput& in) {
  if (in.scene.models.empty()) return 0;
  int64_t sum = 0;
  for (const auto& [id, model] : in.scene.models) {
    glm::vec3 lo(1e30f), hi(-1e30f);
    for (const glm::vec3& p : in.meshes.at(model.mesh.hash).positions) {
      const glm::vec3 w(model.world * glm::vec4(p, 1.0f));
      lo = glm::min(lo, w);
      hi = glm::max(hi, w);
    }
    for (const auto& [lid, l] : in.scene.lights) {
      const bool bounded = l.type != LightType::kDirectional && l.range > 0;
      if (!bounded || glm::length(glm::clamp(l.position, lo, hi) - l.position) < l.range) ++sum;
    }
  }
  return static_cast<double>(sum) / static_cast<double>(in.scene.models.size());
}

double Seconds(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// One case, in this process. Prints one JSON object; returns the exit code.
int RunCase(const Flags& f) {
  const int lights = f.lights[0];
  const auto t0 = std::chrono::steady_clock::now();
  absl::StatusOr<BakeInput> input = MakeCityScene(OptionsFor(f, lights));
  if (!input.ok()) {
    std::printf("%s\n",
                json{{"lights", lights}, {"error", input.status().ToString()}}.dump().c_str());
    return 1;
  }
  const auto t1 = std::chrono::steady_clock::now();
  std::string device;
  std::map<std::string, double> stage_s;  // wall seconds between progress reports, per stage
  std::string stage = "validate";
  auto mark = t1;
  absl::StatusOr<BakeOutput> out = Bake(*input, [&](const BakeProgress& p) {
    const auto now = std::chrono::steady_clock::now();
    stage_s[stage] += Seconds(mark, now);
    mark = now;
    stage = p.stage;
    const std::string prefix = "Vulkan device: ";
    if (p.stage == "setup" && p.message.rfind(prefix, 0) == 0)
      device = p.message.substr(prefix.size());
  });
  const auto t2 = std::chrono::steady_clock::now();
  stage_s[stage] += Seconds(mark, t2);
  json j = bench::WithUsage({{"lights", lights},
                             {"point_lights", lights},
                             {"suns", 1},
                             {"lights_total", input->scene.lights.size()},
                             {"models", input->scene.models.size()},
                             {"mean_lights_per_model", MeanLightsPerModel(*input)},
                             {"scene_build_s", Seconds(t0, t1)},
                             {"vulkan_device", device}});
  if (!out.ok()) {
    j["error"] = out.status().ToString();
    std::printf("%s\n", j.dump().c_str());
    return 1;
  }
  const double wall = Seconds(t1, t2);
  j["wall_s"] = wall;
  j["texels"] = out->texels;
  j["texels_per_s"] = wall > 0 ? static_cast<double>(out->texels) / wall : 0.0;
  j["stage_s"] = stage_s;
  j["warnings"] = out->warnings.size();
  if (!out->warnings.empty())
    j["first_warning"] = out->warnings[0].entity_id + ": " + out->warnings[0].message;
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

// Re-executes this binary for one case and returns the JSON it printed (or an error object).
json RunChild(const Flags& f, int lights) {
  std::vector<std::string> args = {"--child", "--lights", std::to_string(lights)};
  if (f.quick) args.push_back("--quick");
  if (f.density > 0) args.insert(args.end(), {"--density", std::to_string(f.density)});
  if (f.supersample > 0) args.insert(args.end(), {"--supersample", std::to_string(f.supersample)});
  return bench::RunChild(args, {{"lights", lights}});
}

// Runs one case `repeat` times; the first run's JSON with wall_s = the median run's (its
// texels_per_s to match), wall_s_min, every run's wall time, and the largest peak RSS.
json RunRepeated(const Flags& f, int lights) {
  json first;
  std::vector<double> walls;
  double rss = 0;
  for (int r = 0; r < f.repeat; ++r) {
    json c = RunChild(f, lights);
    if (c.contains("error") || !c.contains("wall_s")) return c;
    walls.push_back(c["wall_s"].get<double>());
    rss = std::max(rss, c["peak_rss_mib"].get<double>());
    if (r == 0) first = std::move(c);
  }
  std::vector<double> sorted = walls;
  std::sort(sorted.begin(), sorted.end());
  const double median = sorted.size() % 2
                            ? sorted[sorted.size() / 2]
                            : 0.5 * (sorted[sorted.size() / 2 - 1] + sorted[sorted.size() / 2]);
  first["wall_s"] = median;
  first["wall_s_min"] = sorted.front();
  first["runs_wall_s"] = walls;
  first["texels_per_s"] = median > 0 ? first["texels"].get<double>() / median : 0.0;
  first["peak_rss_mib"] = rss;
  return first;
}

int Main(int argc, char** argv) {
  Flags f;
  std::string error;
  if (!ParseFlags(argc, argv, &f, &error)) {
    std::fprintf(stderr, "bench_direct_lights: %s\n", error.c_str());
    return 2;
  }
  if (f.child) return RunCase(f);

  // Scene facts without the GPU (geometry does not depend on the light count).
  absl::StatusOr<BakeInput> scene = MakeCityScene(OptionsFor(f, 0));
  if (!scene.ok()) {
    std::fprintf(stderr, "bench_direct_lights: %s\n", scene.status().ToString().c_str());
    return 1;
  }
  json doc = bench::DocumentHead("direct_lights", CLOUDGI_BAKER_VERSION, "bench_direct_lights",
                                 argc, argv);
  doc["scene"] = {{"models", scene->scene.models.size()},
                  {"texels", CityTexels(*scene)},
                  {"texel_density", scene->settings.texel_density},
                  {"supersample", scene->settings.supersample},
                  {"repeat", f.repeat},
                  {"quick", f.quick}};
  json cases = json::array();
  std::map<int, double> wall;
  bool ok = true;
  for (int lights : f.lights) {
    std::fprintf(stderr, "bench_direct_lights: %d point lights ...\n", lights);
    json c = RunRepeated(f, lights);
    if (c.contains("error")) ok = false;
    if (c.contains("wall_s")) wall[lights] = c["wall_s"].get<double>();
    if (c.contains("vulkan_device")) doc["machine"]["vulkan_device"] = c["vulkan_device"];
    cases.push_back(std::move(c));
  }
  doc["cases"] = cases;
  doc["time_ratio_100_over_1"] =
      wall.count(100) && wall.count(1) && wall[1] > 0 ? json(wall[100] / wall[1]) : json(nullptr);
  if (wall.size() >= 2) {
    const auto lo = wall.begin(), hi = std::prev(wall.end());
    doc["time_ratio_max_over_min_lights"] = {
        {"lights", {lo->first, hi->first}},
        {"ratio", lo->second > 0 ? hi->second / lo->second : 0}};
  }
  std::printf("%s\n", doc.dump(2).c_str());
  return ok ? 0 : 1;
}

}  // namespace
}  // namespace cloudgi

int main(int argc, char** argv) { return cloudgi::Main(argc, argv); }
