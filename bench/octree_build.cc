// Times BuildOctree (GPU, lavapipe here) and the CPU reference on random surfels; prints JSON.
// Usage: octree_build [surfels=1000000]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "server/bake/octree/octree.h"
#include "server/gpu/context.h"

namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

}  // namespace

int main(int argc, char** argv) {
  using namespace cloudgi;
  const size_t n = argc > 1 ? std::strtoul(argv[1], nullptr, 10) : 1000000;
  const Bounds box{glm::vec3(0.0f), glm::vec3(40.0f, 10.0f, 40.0f)};
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<Surfel> surfels(n);
  for (Surfel& s : surfels) {
    s.position = box.lo + glm::vec3(u(rng), u(rng), u(rng)) * (box.hi - box.lo);
    s.normal = glm::normalize(glm::vec3(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f) + 1e-3f);
    s.area = 0.01f;
    s.radiosity = glm::vec3(u(rng), u(rng), u(rng));
  }
  absl::StatusOr<gpu::Context> ctx = gpu::Context::Create();
  if (!ctx.ok()) {
    std::fprintf(stderr, "no Vulkan device: %s\n", std::string(ctx.status().message()).c_str());
    return 1;
  }
  auto t0 = std::chrono::steady_clock::now();
  absl::StatusOr<Octree> gpu_tree = BuildOctree(*ctx, surfels, box);
  const double gpu_s = Seconds(t0);
  t0 = std::chrono::steady_clock::now();
  absl::StatusOr<Octree> cpu_tree = BuildOctreeCpu(surfels, box);
  const double cpu_s = Seconds(t0);
  if (!gpu_tree.ok() || !cpu_tree.ok()) {
    std::fprintf(stderr, "build failed: %s / %s\n",
                 std::string(gpu_tree.status().message()).c_str(),
                 std::string(cpu_tree.status().message()).c_str());
    return 1;
  }
  std::printf(
      "{\"device\": \"%s\", \"surfels\": %zu, \"nodes\": %zu, \"leaves\": %u, "
      "\"gpu_build_s\": %.3f, \"cpu_reference_s\": %.3f}\n",
      ctx->device_name().c_str(), n, gpu_tree->nodes.size(),
      uint32_t(std::count_if(gpu_tree->nodes.begin(), gpu_tree->nodes.end(),
                             [](const OctreeNode& node) { return node.is_leaf(); })),
      gpu_s, cpu_s);
  return 0;
}
