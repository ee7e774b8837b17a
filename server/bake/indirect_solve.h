// Internal to the indirect stage (indirect.cc): the bounces of a surfel set through the octree
// gather, whole or in parts (a tiled bake's coarse cloud).
#ifndef CLOUDGI_SERVER_BAKE_INDIRECT_SOLVE_H_
#define CLOUDGI_SERVER_BAKE_INDIRECT_SOLVE_H_

#include <cstddef>
#include <glm/glm.hpp>
#include <vector>

#include "absl/status/statusor.h"
#include "server/bake/far_field.h"
#include "server/bake/surfel_set.h"

namespace cloudgi {

// A tiled bake's coarse solve in parts (issue 5): the receivers of a few neighbouring tiles at
// a time, lit by the coarse surfels of the models within their margins as they are and by the
// rest of the world merged into clusters as a tile's far field is (far_field.h). One tree over
// every coarse surfel grew the solve's memory with the world's area (the 1 km² city's solve
// peaked at 137.6 MiB whole, 134.2 in parts; 118.8 at 0.06 km²).
struct SolvePart {
  size_t begin = 0, end = 0;   // the part's receivers: set.surfels[begin, end)
  std::vector<size_t> nearby;  // scene-order model indices whose surfels are seen as they are
};
struct SolveParts {
  std::vector<SolvePart> parts;
  size_t model_count = 0;  // scene models
  float ratio = kFarClusterRatio;
};

using PerBounce = std::vector<std::vector<glm::vec3>>;

// The bounces (design §4 step 6). B₀ = emission + ρ·E_direct; bounce k gathers E_k from B_{k−1}
// and sets B_k = emission + ρ·(E_direct + E_k), so E_k holds the light that bounced 1..k times
// (and the sky). E_indirect = E_N. bounces = 0 gathers once with B = emission: sky (with its
// occlusion) and emissive surfaces, seen directly.
// Only the last gather runs at every surfel: the earlier ones only feed the next bounce's
// radiosity, which the next gather integrates (smooths) again, so they run at the coarse
// surfels (a quarter) and are interpolated to the rest.
// `inside` receives per surfel whether most of its hemisphere sees the backs of surfels: it
// lies inside closed geometry (the floor under a box), and its light is seen by nobody.
// `fixed` (may be null): surfels that emit but are not gathered at (a tile's view of the world
// beyond its margin), with `fixed_radiosity[k − 1]` their radiosity in bounce k; both are
// emptied once the last gather's sources hold them. `seen` (may be null) receives, per bounce,
// the radiosity that bounce's gather saw of each surfel of `set`. `tiled`: a solve of a tiled
// bake (a tile's or the coarse cloud's), which gives its freed heap back before each gather.
// `parts` (may be null; not with `fixed`): each bounce gathers part by part (SolveParts).
absl::StatusOr<std::vector<glm::vec3>> SolveBounces(
    const gpu::Context& ctx, SurfelSet& set, const BakeInput& input, const BakeProgressFn& progress,
    bool tiled, std::vector<bool>* inside, std::vector<Surfel>* fixed = nullptr,
    PerBounce* fixed_radiosity = nullptr, PerBounce* seen = nullptr,
    const SolveParts* parts = nullptr);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_INDIRECT_SOLVE_H_
