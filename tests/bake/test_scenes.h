// Scenes built in code for the baker tests.
#ifndef CLOUDGI_TESTS_BAKE_TEST_SCENES_H_
#define CLOUDGI_TESTS_BAKE_TEST_SCENES_H_

#include <glm/glm.hpp>
#include <string>

#include "common/digest.h"
#include "common/mesh_blob.h"
#include "server/bake/bake.h"

namespace cloudgi::testing {

// A side x side quad in the y = 0 plane centred on the origin, normal +y (counter-clockwise
// seen from +y). TEXCOORD_1 maps world x -> u and world z -> v over [uv_lo, uv_hi]^2.
inline MeshData Quad(float side, float uv_lo = 0.0f, float uv_hi = 1.0f, bool normals = true) {
  const float h = side / 2;
  MeshData m;
  m.positions = {{-h, 0, -h}, {h, 0, -h}, {h, 0, h}, {-h, 0, h}};
  if (normals) m.normals.assign(4, {0, 1, 0});
  m.uv1 = {{uv_lo, uv_lo}, {uv_hi, uv_lo}, {uv_hi, uv_hi}, {uv_lo, uv_hi}};
  m.indices = {0, 2, 1, 0, 3, 2};
  m.primitives = {{0, 6}};
  return m;
}

// Adds `mesh` as model `id` (mesh name "<id>_mesh") with one default material per primitive.
inline Model& AddModel(BakeInput& input, const std::string& id, const MeshData& mesh,
                       const glm::mat4& world = glm::mat4(1.0f)) {
  const Digest digest = DigestOf(EncodeMesh(mesh));
  input.meshes[digest.hash] = mesh;
  Model& m = input.scene.models[id];
  m.id = id;
  m.name = id + "_mesh";
  m.mesh = digest;
  m.world = world;
  m.material_ids.assign(mesh.primitives.size(), "");
  return m;
}

inline Light& AddLight(BakeInput& input, const std::string& id, LightType type) {
  Light& l = input.scene.lights[id];
  l.id = id;
  l.type = type;
  return l;
}

// World position of texel (x, y) of an n x n lightmap of Quad(side) (full UV range).
inline glm::vec3 QuadTexelCentre(float side, int n, int x, int y) {
  return {-side / 2 + side * (x + 0.5f) / n, 0.0f, -side / 2 + side * (y + 0.5f) / n};
}

}  // namespace cloudgi::testing

#endif  // CLOUDGI_TESTS_BAKE_TEST_SCENES_H_
