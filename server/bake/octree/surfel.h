// One surfel of the indirect-light point cloud (design §4, seed "Point cloud generation").
#ifndef CLOUDGI_SERVER_BAKE_OCTREE_SURFEL_H_
#define CLOUDGI_SERVER_BAKE_OCTREE_SURFEL_H_

#include <glm/glm.hpp>

namespace cloudgi {

// World space, metres. `area` in m² (already scaled by coverage and alpha), colours linear RGB:
// `emission` and `radiosity` are exitance B in lm/m² (radiance × π for a Lambertian surfel).
struct Surfel {
  glm::vec3 position{0.0f};
  glm::vec3 normal{0.0f, 0.0f, 1.0f};  // unit length
  float area = 0.0f;
  glm::vec3 albedo{0.0f};
  glm::vec3 emission{0.0f};
  glm::vec3 radiosity{0.0f};
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_OCTREE_SURFEL_H_
