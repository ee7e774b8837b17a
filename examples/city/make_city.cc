// Writes a procedural city (examples/city/city.h) as glTF: OUT.gltf + OUT.bin beside it, and
// prints a one-line JSON summary on stdout.
//
// Usage: make_city [--side M] [--texel-density D] [--seed N] [--no-check] [-o out/city.gltf]
//   --side M           world side in metres (default 500: 0.25 km^2; 1000 = 1 km^2)
//   --texel-density D  lightmap texels per metre the UV gaps are sized for (default 16); pass
//                      the same value to `cloudgi bake --texel-density`
//   --seed N           decimal or 0x-hex (default: CityWorldOptions' seed)
//   --no-check         skip the baker's input validation and UV overlap refusal before writing
//   -o PATH            output .gltf (default out/city/city.gltf; its folder is created)
// Exit status: 0 on success, 2 on a usage error, 1 with a one-line reason otherwise.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <system_error>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "examples/city/city.h"
#include "examples/city/write_gltf.h"
#include "server/bake/uv_analysis.h"
#include "server/bake/validate.h"

namespace cloudgi {
namespace {

constexpr char kUsage[] =
    "usage: make_city [--side M] [--texel-density D] [--seed N] [--no-check] [-o out.gltf]\n";

int Usage(const std::string& why) {
  std::fprintf(stderr, "make_city: %s\n%s", why.c_str(), kUsage);
  return 2;
}

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "make_city: %s\n", std::string(status.message()).c_str());
  return 1;
}

int Run(int argc, char** argv) {
  CityWorldOptions options;
  std::string out = "out/city/city.gltf";
  bool check = true;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "-h" || arg == "--help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (arg == "--no-check") {
      check = false;
      continue;
    }
    if (i + 1 >= argc) return Usage(absl::StrCat("'", arg, "' needs a value or is unknown"));
    const std::string value = argv[++i];
    if (arg == "--side") {
      if (!absl::SimpleAtof(value, &options.side_m)) return Usage("--side needs metres");
    } else if (arg == "--texel-density") {
      if (!absl::SimpleAtof(value, &options.texel_density)) {
        return Usage("--texel-density needs texels per metre");
      }
    } else if (arg == "--seed") {
      char* end = nullptr;
      options.seed = std::strtoull(value.c_str(), &end, 0);
      if (value.empty() || *end != '\0') return Usage("--seed needs an integer");
    } else if (arg == "-o") {
      out = value;
    } else {
      return Usage(absl::StrCat("unknown option '", arg, "'"));
    }
  }
  const auto start = std::chrono::steady_clock::now();
  absl::StatusOr<BakeInput> city = MakeCity(options);
  if (!city.ok()) return Fail(city.status());
  const auto generated = std::chrono::steady_clock::now();
  if (check) {
    // What the baker would refuse, caught here rather than after an upload.
    absl::Status st = ValidateBakeInput(*city);
    if (st.ok()) st = RefuseOverlappingUvs(*city);
    if (!st.ok()) return Fail(st);
  }
  const auto checked = std::chrono::steady_clock::now();
  const std::filesystem::path folder = std::filesystem::path(out).parent_path();
  std::error_code ec;
  if (!folder.empty()) std::filesystem::create_directories(folder, ec);
  if (ec) {
    return Fail(
        absl::InternalError(absl::StrCat("cannot create '", folder.string(), "': ", ec.message())));
  }
  absl::StatusOr<GltfWriteResult> written = WriteGltf(*city, out);
  if (!written.ok()) return Fail(written.status());
  const auto done = std::chrono::steady_clock::now();

  int64_t triangles = 0, texels = 0;
  int buildings = 0, lamps = 0, point_lights = 0;
  for (const auto& [id, model] : city->scene.models) {
    const MeshData& mesh = city->meshes.at(model.mesh.hash);
    triangles += static_cast<int64_t>(mesh.indices.size() / 3);
    const int64_t size = LightmapSizeFor(model, mesh, city->settings);
    texels += size * size;
    buildings += id.find("/building_") != std::string::npos;
    lamps += id.rfind("lamp/", 0) == 0;
  }
  for (const auto& [id, light] : city->scene.lights) {
    point_lights += light.type == LightType::kPoint;
  }
  auto seconds = [](auto a, auto b) { return std::chrono::duration<double>(b - a).count(); };
  const nlohmann::json summary = {
      {"gltf", written->gltf_path},
      {"side_m", options.side_m},
      {"area_m2", static_cast<double>(options.side_m) * options.side_m},
      {"models", city->scene.models.size()},
      {"buildings", buildings},
      {"lamps", lamps},
      {"lights", city->scene.lights.size()},
      {"point_lights", point_lights},
      {"materials", city->scene.materials.size()},
      {"meshes", city->meshes.size()},
      {"triangles", triangles},
      {"texel_density", options.texel_density},
      {"lightmap_texels", texels},
      {"bytes", written->gltf_bytes + written->bin_bytes},
      {"gltf_bytes", written->gltf_bytes},
      {"bin_bytes", written->bin_bytes},
      {"generate_s", seconds(start, generated)},
      {"check_s", seconds(generated, checked)},
      {"write_s", seconds(checked, done)},
  };
  std::printf("%s\n", summary.dump().c_str());
  return 0;
}

}  // namespace
}  // namespace cloudgi

int main(int argc, char** argv) { return cloudgi::Run(argc, argv); }
