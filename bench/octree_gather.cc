// Times GatherIrradiance (GPU, lavapipe here), with and without occlusion culling, and its CPU
// reference on a closed coloured room of surfels (the gather's typical input); prints JSON,
// including seconds per 10k receivers.
// Usage: octree_gather [receivers=2000] [surfels_per_wall_side=16] [resolution=16]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "bench/child_runner.h"
#include "server/bake/octree/gather.h"
#include "server/gpu/context.h"

namespace {

using namespace cloudgi;

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// The six inward walls of a 4 m cube, n × n surfels each, radiosity varying by wall, plus a
// bright occluding quad inside (so cuts see both near and far geometry).
std::vector<Surfel> Room(int n) {
  std::vector<Surfel> out;
  const float side = 4.0f;
  const auto quad = [&out](glm::vec3 c, glm::vec3 u, glm::vec3 v, glm::vec3 nrm, int m,
                           glm::vec3 b) {
    const float area = glm::length(glm::cross(u, v)) / float(m * m);
    for (int j = 0; j < m; ++j) {
      for (int i = 0; i < m; ++i) {
        const glm::vec3 p = c + u * ((float(i) + 0.5f) / float(m) - 0.5f) +
                            v * ((float(j) + 0.5f) / float(m) - 0.5f);
        Surfel s;
        s.position = p;
        s.normal = nrm;
        s.area = area;
        s.radiosity = b;
        out.push_back(s);
      }
    }
  };
  for (int axis = 0; axis < 3; ++axis) {
    const glm::vec3 e(axis == 0, axis == 1, axis == 2);
    const glm::vec3 u = glm::vec3(axis == 1, axis == 2, axis == 0) * side;
    const glm::vec3 v = glm::vec3(axis == 2, axis == 0, axis == 1) * side;
    const glm::vec3 c(0.5f * side);
    quad(c - e * (0.5f * side), u, v, e, n, glm::vec3(0.5f + 0.2f * axis, 0.6f, 0.3f));
    quad(c + e * (0.5f * side), u, v, -e, n, glm::vec3(0.3f, 0.4f + 0.2f * axis, 0.6f));
  }
  quad(glm::vec3(2.0f, 2.4f, 2.0f), glm::vec3(1.6f, 0, 0), glm::vec3(0, 0, 1.6f),
       glm::vec3(0, -1, 0), n / 2, glm::vec3(4.0f, 0.5f, 0.2f));
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  const int count = argc > 1 ? std::atoi(argv[1]) : 2000;
  const int n = argc > 2 ? std::atoi(argv[2]) : 16;
  GatherOptions o;
  o.resolution = argc > 3 ? std::atoi(argv[3]) : 16;
  o.sky_radiance = glm::vec3(1.0f);
  const std::vector<Surfel> surfels = Room(n);
  // Half the receivers on the walls (surfels gathering from surfels), half in the air.
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<Receiver> rx;
  for (int i = 0; i < count; ++i) {
    if (i % 2 == 0) {
      const Surfel& s = surfels[size_t(rng() % surfels.size())];
      rx.push_back({s.position, s.normal});
    } else {
      const glm::vec3 d(g(rng), g(rng), g(rng));
      rx.push_back({glm::vec3(0.2f) + glm::vec3(u(rng), u(rng), u(rng)) * 3.6f,
                    glm::normalize(d + glm::vec3(1e-4f))});
    }
  }
  absl::StatusOr<gpu::Context> ctx = gpu::Context::Create();
  if (!ctx.ok()) {
    std::fprintf(stderr, "no Vulkan device: %s\n", std::string(ctx.status().message()).c_str());
    return 1;
  }
  const Bounds box{glm::vec3(0.0f), glm::vec3(4.0f)};
  absl::StatusOr<Octree> tree = BuildOctree(*ctx, surfels, box);
  if (!tree.ok()) {
    std::fprintf(stderr, "build failed: %s\n", std::string(tree.status().message()).c_str());
    return 1;
  }
  auto t0 = std::chrono::steady_clock::now();
  const double cpu0 = bench::ProcessCpuSeconds();
  absl::StatusOr<std::vector<glm::vec3>> gpu_e = GatherIrradiance(*ctx, *tree, surfels, rx, o);
  const double gpu_s = Seconds(t0);
  const double gpu_cpu_s = bench::ProcessCpuSeconds() - cpu0;
  // The same gather without occlusion culling (GatherOptions::occlusion_cull): what it saves.
  GatherOptions all = o;
  all.occlusion_cull = false;
  t0 = std::chrono::steady_clock::now();
  const double all_cpu0 = bench::ProcessCpuSeconds();
  absl::StatusOr<std::vector<glm::vec3>> all_e = GatherIrradiance(*ctx, *tree, surfels, rx, all);
  const double all_s = Seconds(t0);
  const double all_cpu_s = bench::ProcessCpuSeconds() - all_cpu0;
  t0 = std::chrono::steady_clock::now();
  absl::StatusOr<std::vector<glm::vec3>> cpu_e = GatherIrradianceCpu(*tree, surfels, rx, o);
  const double cpu_s = Seconds(t0);
  for (const auto* e : {&gpu_e, &all_e, &cpu_e}) {
    if (!e->ok()) {
      std::fprintf(stderr, "gather failed: %s\n", std::string(e->status().message()).c_str());
      return 1;
    }
  }
  double max_diff = 0.0, culling_diff = 0.0;
  for (size_t i = 0; i < rx.size(); ++i) {
    const glm::vec3 d = glm::abs((*gpu_e)[i] - (*cpu_e)[i]);
    max_diff = std::max({max_diff, double(d.x), double(d.y), double(d.z)});
    const glm::vec3 c = glm::abs((*gpu_e)[i] - (*all_e)[i]);
    culling_diff = std::max({culling_diff, double(c.x), double(c.y), double(c.z)});
  }
  std::printf(
      "{\"device\": \"%s\", \"surfels\": %zu, \"nodes\": %zu, \"receivers\": %d, "
      "\"resolution\": %d, \"gpu_s\": %.3f, \"gpu_s_per_10k\": %.2f, \"gpu_process_cpu_s\": %.3f, "
      "\"gpu_no_occlusion_cull_s\": %.3f, \"gpu_no_occlusion_cull_process_cpu_s\": %.3f, "
      "\"occlusion_cull_max_abs_diff\": %.3g, \"cpu_s\": %.3f, "
      "\"cpu_s_per_10k\": %.2f, \"max_abs_diff\": %.3g}\n",
      ctx->device_name().c_str(), surfels.size(), tree->nodes.size(), count, o.resolution, gpu_s,
      gpu_s * 1e4 / count, gpu_cpu_s, all_s, all_cpu_s, culling_diff, cpu_s, cpu_s * 1e4 / count,
      max_diff);
  return 0;
}
