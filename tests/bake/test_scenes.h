// Scenes built in code for the baker tests.
#ifndef CLOUDGI_TESTS_BAKE_TEST_SCENES_H_
#define CLOUDGI_TESTS_BAKE_TEST_SCENES_H_

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <map>
#include <string>
#include <vector>

#include "common/digest.h"
#include "common/gltf_import.h"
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

// The scene and meshes of a glTF file as a BakeInput with default settings.
inline absl::StatusOr<BakeInput> ImportForBake(const std::string& path) {
  absl::StatusOr<ImportedScene> scene = ImportGltf(path);
  if (!scene.ok()) return scene.status();
  BakeInput in;
  in.scene = std::move(scene->scene);
  in.meshes = std::move(scene->meshes);
  return in;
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

// What a bake with `supersample`² samples per texel stores for a smooth quantity f(p) on the
// quad: the mean of f over the texel's sample centres (world points on the quad).
template <typename F>
float QuadTexelMean(float side, int n, int x, int y, int supersample, F f) {
  double sum = 0;
  for (int j = 0; j < supersample; ++j) {
    for (int i = 0; i < supersample; ++i) {
      const float u = (x + (i + 0.5f) / supersample) / n, v = (y + (j + 0.5f) / supersample) / n;
      sum += f(glm::vec3(-side / 2 + side * u, 0.0f, -side / 2 + side * v));
    }
  }
  return static_cast<float>(sum / (supersample * supersample));
}

// Unshadowed radiance (cd/m^2) of a white Lambertian texel at p (normal n) from a point or spot
// light: E / pi with the glTF range window and spot falloff, as the baker defines them.
inline float PointRadiance(const Light& l, glm::vec3 p, glm::vec3 n) {
  const glm::vec3 d = l.position - p;
  const float dist = glm::length(d);
  float e = l.intensity * std::max(0.0f, glm::dot(n, d / dist)) / (dist * dist);
  if (l.range > 0) {
    const float w = std::clamp(1.0f - std::pow(dist / l.range, 4.0f), 0.0f, 1.0f);
    e *= w * w;
  }
  if (l.type == LightType::kSpot) {
    const float cd = glm::dot(glm::normalize(l.direction), -d / dist);
    const float co = std::cos(l.outer_cone_angle), ci = std::cos(l.inner_cone_angle);
    const float t = std::clamp((cd - co) / std::max(1e-3f, ci - co), 0.0f, 1.0f);
    e *= t * t;
  }
  return e / 3.14159265358979f;
}

// Bakes `in`, expecting success; the lightmaps by model id, and the bake's warnings when asked.
inline std::map<std::string, Lightmap> BakeAll(const BakeInput& in,
                                               std::vector<BakeWarning>* warnings = nullptr) {
  std::map<std::string, Lightmap> out;
  absl::StatusOr<BakeOutput> baked = Bake(in, nullptr);
  EXPECT_TRUE(baked.ok()) << baked.status();
  if (!baked.ok()) return out;
  if (warnings) *warnings = baked->warnings;
  for (Lightmap& lm : baked->lightmaps) out[lm.model_id] = std::move(lm);
  return out;
}

// The unit cube [-0.5, 0.5] x [0, 1] x [-0.5, 0.5] as six single-sided walls facing inwards:
// each wall is the y = 0 Quad(1) placed by `world`.
struct Wall {
  const char* id;
  glm::mat4 world;
};
inline std::vector<Wall> BoxWalls() {
  constexpr float kHalfPi = 1.5707963f;
  const glm::mat4 I(1.0f);
  const auto rz = [&](float a) { return glm::rotate(I, a, glm::vec3(0, 0, 1)); };
  const auto rx = [&](float a) { return glm::rotate(I, a, glm::vec3(1, 0, 0)); };
  const auto at = [&](float x, float y, float z) { return glm::translate(I, glm::vec3(x, y, z)); };
  return {{"floor", I},
          {"ceiling", at(0, 1, 0) * rx(2 * kHalfPi)},
          {"wall_left", at(-0.5f, 0.5f, 0) * rz(-kHalfPi)},
          {"wall_right", at(0.5f, 0.5f, 0) * rz(kHalfPi)},
          {"wall_back", at(0, 0.5f, -0.5f) * rx(kHalfPi)},
          {"wall_front", at(0, 0.5f, 0.5f) * rx(-kHalfPi)}};
}

// Calls fn(texel index, triangle index, mesh-space position) for every texel centre
// ((x + 1/2)/size, (y + 1/2)/size) of a size x size lightmap that a TEXCOORD_1 triangle covers
// (rows are v down, as Lightmap::At reads them). A brute-force reference raster for tests.
template <typename Fn>
void ForEachCoveredTexel(const MeshData& mesh, int size, Fn&& fn) {
  for (size_t i = 0; i + 2 < mesh.indices.size(); i += 3) {
    const glm::vec2 a = mesh.uv1[mesh.indices[i]] * float(size);
    const glm::vec2 b = mesh.uv1[mesh.indices[i + 1]] * float(size);
    const glm::vec2 c = mesh.uv1[mesh.indices[i + 2]] * float(size);
    const float area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    if (area == 0) continue;
    for (int y = 0; y < size; ++y) {
      for (int x = 0; x < size; ++x) {
        const glm::vec2 p(x + 0.5f, y + 0.5f);
        const float u = ((c.x - b.x) * (p.y - b.y) - (c.y - b.y) * (p.x - b.x)) / area;
        const float v = ((a.x - c.x) * (p.y - c.y) - (a.y - c.y) * (p.x - c.x)) / area;
        if (u < 0 || v < 0 || u + v > 1) continue;
        fn(static_cast<size_t>(y) * size + x, static_cast<int>(i / 3),
           u * mesh.positions[mesh.indices[i]] + v * mesh.positions[mesh.indices[i + 1]] +
               (1 - u - v) * mesh.positions[mesh.indices[i + 2]]);
      }
    }
  }
}

// A closed box (`closed`, 6 walls) against the same box with one wall removed (`open`, the lit
// control): every texel of every remaining wall is below 0.1% of the control (+ `abs_floor`),
// and at least `min_lit_walls` control walls are lit (max texel above `lit_level`).
inline void ExpectDarkAgainstControl(const std::map<std::string, Lightmap>& closed,
                                     const std::map<std::string, Lightmap>& open, float lit_level,
                                     float abs_floor, int min_lit_walls,
                                     const std::string& context) {
  ASSERT_EQ(closed.size(), 6u);
  ASSERT_EQ(open.size(), 5u);
  int lit_walls = 0;
  for (const auto& [id, lit] : open) {
    const Lightmap& dark = closed.at(id);
    float lit_max = 0;
    for (int y = 0; y < lit.height; ++y) {
      for (int x = 0; x < lit.width; ++x) lit_max = std::max(lit_max, lit.At(x, y).r);
    }
    lit_walls += lit_max > lit_level;
    for (int y = 0; y < lit.height; ++y) {
      for (int x = 0; x < lit.width; ++x) {
        EXPECT_LE(dark.At(x, y).r, 1e-3f * lit.At(x, y).r + abs_floor)
            << id << " texel " << x << "," << y << " lit control " << lit.At(x, y).r << " "
            << context;
      }
    }
  }
  EXPECT_GE(lit_walls, min_lit_walls) << "the control must light the inside; " << context;
}

}  // namespace cloudgi::testing

#endif  // CLOUDGI_TESTS_BAKE_TEST_SCENES_H_
