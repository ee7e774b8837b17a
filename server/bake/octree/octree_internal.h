// Helpers shared by the CPU reference and the GPU builder (not part of the API).
#ifndef CLOUDGI_SERVER_BAKE_OCTREE_OCTREE_INTERNAL_H_
#define CLOUDGI_SERVER_BAKE_OCTREE_OCTREE_INTERNAL_H_

#include <vector>

#include "server/bake/octree/octree.h"

namespace cloudgi {

// 1024 / (largest side of `bounds`): metres -> leaf cells; 0 for a point-sized box.
float MortonScale(const Bounds& bounds);

// Sets the means from the area-weighted sums (box centre and zero normal for zero area).
void FinishMeans(const glm::vec3& wpos, const glm::vec3& wnrm, OctreeNode* node);

// Concatenates per-level nodes (index = level, `first` of inner nodes level-local) root first,
// making inner `first` indices global.
Octree AssembleLevels(const Bounds& bounds, std::vector<std::vector<OctreeNode>> levels);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_OCTREE_OCTREE_INTERNAL_H_
