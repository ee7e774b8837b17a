// The world beyond a tile's margin as the tile's gathers see it (issue 5, design §4 step 1).
// A tile lights its fine surfels with the coarse whole-scene cloud's surfels of every model it
// does not hold. Handing the gather all of them would make each tile's octree and gather grow
// with the world, and the whole bake quadratic in its area. So far surfels are merged into
// clusters whose side grows in proportion to their distance from the tile's receivers: the
// solid angle a cluster subtends stays below what the gather merges into one node anyway, and
// the number of clusters grows only with the logarithm of the world's size. The coarse cloud's
// own solve sees the world beyond a part's tiles the same way (indirect.cc, SolveParts).
#ifndef CLOUDGI_SERVER_BAKE_FAR_FIELD_H_
#define CLOUDGI_SERVER_BAKE_FAR_FIELD_H_

#include <vector>

#include "absl/types/span.h"
#include "server/bake/indirect.h"
#include "server/bake/lights.h"

namespace cloudgi {

// Cluster side / distance (m/m) from the receivers' bounds. 0.1 → a cluster subtends at most
// ~0.01 sr, a tenth of the bake's gather cut (kBakeMaxSolidAngle, 0.1 sr in indirect.cc), so
// the gather would have merged it into one node with its neighbours in any case.
inline constexpr float kFarClusterRatio = 0.1f;
static_assert(kFarClusterRatio == BakeSettings{}.far_cluster_ratio);

struct FarField {
  std::vector<Surfel> surfels;                    // world m; radiosity unused (per bounce below)
  std::vector<std::vector<glm::vec3>> radiosity;  // [bounce − 1][surfel], lm/m²
};

// The surfels of models with !near[model] (scene-order index) and !skip[i], merged by cell:
// cells on a power-of-two ladder of sides (the cloud's mean spacing × 2^L, the largest not
// above ratio × distance to `receivers`), one cluster per cell and per dominant normal axis
// (±x, ±y, ±z: a wall and the ground beside it never merge). A cluster keeps its members' power
// per bounce: area = |Σ A n| (projected on the mean normal), B = Σ A B / area. Surfels nearer
// than two spacings' worth of cell stay as they are. Deterministic (cell order).
// `radiosity[k][i]` is surfel i's radiosity in bounce k + 1 (lm/m²); `skip` may be null.
FarField MergeFarField(absl::Span<const Surfel> surfels, absl::Span<const int32_t> models,
                       const std::vector<absl::Span<const glm::vec3>>& radiosity,
                       const std::vector<bool>* skip, const std::vector<bool>& near,
                       const Bounds& receivers, float ratio = kFarClusterRatio);

// A tile's far field: the coarse cloud's surfels of the models it does not hold.
FarField MergeFarField(const CoarseView& coarse, const std::vector<bool>& near,
                       const Bounds& receivers, float ratio = kFarClusterRatio);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_FAR_FIELD_H_
