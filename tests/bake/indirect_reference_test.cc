// The baker's indirect light on the Cornell box against a brute-force reference written here: a
// CPU Monte-Carlo path tracer over the actual triangles (not surfels), Lambertian with the
// materials' albedo, next-event estimation of the point light at every bounce. Compared per
// texel: bake(bounces = 3) − bake(bounces = 0), i.e. E_indirect / π, relative RMSE ≤ 10 %
// (issue 4, "Tests"). Also shows that direct × Σρⁱ, the shortcut the furnace would allow, is far
// off here (the room is open and coloured, and the light distribution is uneven).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <glm/glm.hpp>
#include <string>
#include <thread>
#include <vector>

#include "common/gltf_import.h"
#include "server/bake/bake.h"
#include "tests/bake/test_scenes.h"

namespace cloudgi {
namespace {

constexpr float kPi = 3.14159265358979f;

// One world-space triangle: vertex a, edges e1 = b − a and e2 = c − a, unit normal n (the side
// that reflects; the back side is black, as the surfels' back sides are) and albedo.
struct Tri {
  glm::vec3 a, e1, e2, n;
  glm::vec3 albedo;
};

struct Hit {
  int tri = -1;
  float t = 0.0f;
};

// Möller–Trumbore, both sides, nearest hit with t in (0, t_max).
Hit Nearest(const std::vector<Tri>& tris, const glm::vec3& o, const glm::vec3& d, float t_max) {
  Hit best;
  best.t = t_max;
  for (size_t i = 0; i < tris.size(); ++i) {
    const Tri& tr = tris[i];
    const glm::vec3 p = glm::cross(d, tr.e2);
    const float det = glm::dot(tr.e1, p);
    if (std::abs(det) < 1e-12f) continue;
    const float inv = 1.0f / det;
    const glm::vec3 s = o - tr.a;
    const float u = glm::dot(s, p) * inv;
    if (u < 0.0f || u > 1.0f) continue;
    const glm::vec3 q = glm::cross(s, tr.e1);
    const float v = glm::dot(d, q) * inv;
    if (v < 0.0f || u + v > 1.0f) continue;
    const float t = glm::dot(tr.e2, q) * inv;
    if (t > 0.0f && t < best.t) best = {static_cast<int>(i), t};
  }
  return best;
}

struct PointLight {
  glm::vec3 position, color;
  float intensity = 0, range = 0;  // cd, m (0 = unbounded)
};

// Direct irradiance (lux) at y with unit normal n, shadowed by every triangle; the same glTF
// range window as shaders/common.glsl.
glm::vec3 DirectIrradiance(const std::vector<Tri>& tris, const PointLight& l, const glm::vec3& y,
                           const glm::vec3& n) {
  const glm::vec3 to = l.position - y;
  const float dist = glm::length(to);
  const glm::vec3 w = to / dist;
  const float cos_theta = glm::dot(n, w);
  if (cos_theta <= 0.0f) return glm::vec3(0.0f);
  const glm::vec3 o = y + n * 1e-4f;
  if (Nearest(tris, o, w, dist - 2e-4f).tri >= 0) return glm::vec3(0.0f);
  float e = l.intensity / (dist * dist);
  if (l.range > 0) {
    const float r = dist / l.range;
    const float window = std::clamp(1.0f - r * r * r * r, 0.0f, 1.0f);
    e *= window * window;
  }
  return l.color * (e * cos_theta);
}

// Small, fast, reproducible generator (PCG32).
struct Rng {
  uint64_t state;
  explicit Rng(uint64_t seed) : state(seed * 6364136223846793005ull + 1442695040888963407ull) {}
  float Next() {
    const uint64_t old = state;
    state = old * 6364136223846793005ull + 1442695040888963407ull;
    const uint32_t xorshifted = static_cast<uint32_t>(((old >> 18u) ^ old) >> 27u);
    const uint32_t rot = static_cast<uint32_t>(old >> 59u);
    const uint32_t x = (xorshifted >> rot) | (xorshifted << ((32 - rot) & 31));
    return static_cast<float>(x >> 8) * (1.0f / 16777216.0f);
  }
};

// Cosine-distributed direction about unit n (Duff et al. 2017 basis).
glm::vec3 CosineSample(const glm::vec3& n, Rng& rng) {
  const float sign = std::copysign(1.0f, n.z);
  const float a = -1.0f / (sign + n.z);
  const float b = n.x * n.y * a;
  const glm::vec3 t(1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x);
  const glm::vec3 bt(b, sign + n.y * n.y * a, -n.y);
  const float r = std::sqrt(rng.Next()), phi = 2.0f * kPi * rng.Next();
  const float z = std::sqrt(std::max(0.0f, 1.0f - r * r));
  return glm::normalize(t * (r * std::cos(phi)) + bt * (r * std::sin(phi)) + n * z);
}

// E_indirect (lux) at x with unit normal n after `bounces` bounces: paths x ← y1 ← … ← yk
// (k ≤ bounces), each yk lit directly. With cosine sampling π·L(y1) = ρ1 (E_d(y1) + E_ind(y1)),
// so a path adds (ρ1 ⋯ ρk) E_d(yk) at every vertex: no π and no pdf left over.
glm::vec3 ReferenceIndirect(const std::vector<Tri>& tris, const PointLight& light,
                            const glm::vec3& x, const glm::vec3& n, int bounces, int samples,
                            uint64_t seed) {
  Rng rng(seed);
  glm::dvec3 sum(0.0);
  for (int s = 0; s < samples; ++s) {
    glm::vec3 p = x, pn = n, throughput(1.0f);
    for (int k = 0; k < bounces; ++k) {
      const glm::vec3 d = CosineSample(pn, rng);
      const Hit h = Nearest(tris, p + pn * 1e-4f, d, 1e30f);
      if (h.tri < 0) break;  // out of the open side: black sky
      const Tri& tr = tris[static_cast<size_t>(h.tri)];
      if (glm::dot(d, tr.n) >= 0.0f) break;  // back side: black
      p = p + pn * 1e-4f + d * h.t;
      pn = tr.n;
      throughput *= tr.albedo;
      sum += glm::dvec3(throughput * DirectIrradiance(tris, light, p, pn));
    }
  }
  return glm::vec3(sum / static_cast<double>(samples));
}

// Every triangle of the scene in world space with its material's albedo; the normal's side is
// the one the vertex normals point to (walls inwards, boxes outwards).
std::vector<Tri> WorldTriangles(const BakeInput& in) {
  std::vector<Tri> tris;
  for (const auto& [id, model] : in.scene.models) {
    const MeshData& mesh = in.meshes.at(model.mesh.hash);
    for (size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
      glm::vec3 albedo(1.0f);
      const std::string mat = pi < model.material_ids.size() ? model.material_ids[pi] : "";
      if (!mat.empty()) albedo = glm::vec3(in.scene.materials.at(mat).base_color_factor);
      const MeshPrimitiveRange& r = mesh.primitives[pi];
      for (uint32_t i = r.first_index; i + 2 < r.first_index + r.index_count; i += 3) {
        glm::vec3 v[3];
        glm::vec3 vn(0.0f);
        for (int k = 0; k < 3; ++k) {
          const uint32_t idx = mesh.indices[i + k];
          v[k] = glm::vec3(model.world * glm::vec4(mesh.positions[idx], 1.0f));
          if (!mesh.normals.empty())
            vn += glm::vec3(model.world * glm::vec4(mesh.normals[idx], 0.0f));
        }
        Tri t{v[0], v[1] - v[0], v[2] - v[0], glm::vec3(0.0f), albedo};
        t.n = glm::normalize(glm::cross(t.e1, t.e2));
        if (glm::dot(t.n, vn) < 0.0f) t.n = -t.n;
        tris.push_back(t);
      }
    }
  }
  return tris;
}

// A lightmap texel the test compares: its centre's world position and normal, and albedo.
struct Texel {
  const Lightmap* baked0 = nullptr;  // bounces = 0
  const Lightmap* baked3 = nullptr;  // bounces = 3
  std::string model_id;
  int x = 0, y = 0;
  glm::vec3 position, normal, albedo;
};

// Texel centres (x + ½, y + ½)/size covered by a TEXCOORD_1 triangle, with the mesh-space
// position from the barycentric interpolation (lightmap rows are v down, as Lightmap::At reads
// them). Returns the covering triangle's index (index / 3) per texel, -1 = uncovered.
std::vector<int> CoverTexels(const MeshData& mesh, int size, std::vector<glm::vec3>* local_pos) {
  std::vector<int> cover(static_cast<size_t>(size) * size, -1);
  local_pos->assign(cover.size(), glm::vec3(0.0f));
  testing::ForEachCoveredTexel(mesh, size, [&](size_t t, int tri, glm::vec3 q) {
    cover[t] = tri;
    (*local_pos)[t] = q;
  });
  return cover;
}

const Lightmap* FindLightmap(const BakeOutput& out, const std::string& id) {
  for (const Lightmap& lm : out.lightmaps) {
    if (lm.model_id == id) return &lm;
  }
  return nullptr;
}

// Every `stride`-th texel (offset stride/2) of the models whose id contains one of `names`,
// keeping only texels whose 4 neighbours are covered too: the gutter and the seam stitching
// change the texels at chart edges.
std::vector<Texel> PickTexels(const BakeInput& in, const BakeOutput& b0, const BakeOutput& b3,
                              const std::vector<std::string>& names, int stride) {
  std::vector<Texel> out;
  for (const auto& [id, model] : in.scene.models) {
    bool wanted = false;
    for (const std::string& n : names) wanted |= id.find(n) != std::string::npos;
    if (!wanted) continue;
    const Lightmap* l0 = FindLightmap(b0, id);
    const Lightmap* l3 = FindLightmap(b3, id);
    if (l0 == nullptr || l3 == nullptr) continue;
    const MeshData& mesh = in.meshes.at(model.mesh.hash);
    const int size = l0->width;
    std::vector<glm::vec3> local;
    const std::vector<int> cover = CoverTexels(mesh, size, &local);
    const glm::vec3 albedo =
        model.material_ids.empty() || model.material_ids[0].empty()
            ? glm::vec3(1.0f)
            : glm::vec3(in.scene.materials.at(model.material_ids[0]).base_color_factor);
    auto covered = [&](int xx, int yy) { return cover[static_cast<size_t>(yy) * size + xx] >= 0; };
    for (int y = stride / 2; y < size - 1; y += stride) {
      for (int x = stride / 2; x < size - 1; x += stride) {
        if (!covered(x, y) || !covered(x - 1, y) || !covered(x + 1, y) || !covered(x, y - 1) ||
            !covered(x, y + 1))
          continue;
        const size_t t = static_cast<size_t>(y) * size + x;
        const uint32_t tri = static_cast<uint32_t>(cover[t]) * 3;
        glm::vec3 p[3];
        for (int k = 0; k < 3; ++k)
          p[k] = glm::vec3(model.world * glm::vec4(mesh.positions[mesh.indices[tri + k]], 1.0f));
        glm::vec3 n = glm::normalize(glm::cross(p[1] - p[0], p[2] - p[0]));
        if (!mesh.normals.empty()) {
          const glm::vec3 vn(model.world * glm::vec4(mesh.normals[mesh.indices[tri]], 0.0f));
          if (glm::dot(n, vn) < 0.0f) n = -n;
        }
        out.push_back(
            {l0, l3, id, x, y, glm::vec3(model.world * glm::vec4(local[t], 1.0f)), n, albedo});
      }
    }
  }
  return out;
}

// E_indirect / π (the lightmap's unit) per texel, on every core.
std::vector<glm::vec3> Reference(const std::vector<Tri>& tris, const PointLight& light,
                                 const std::vector<Texel>& texels, int samples, uint64_t seed) {
  std::vector<glm::vec3> out(texels.size());
  const unsigned threads = std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::thread> pool;
  for (unsigned w = 0; w < threads; ++w) {
    pool.emplace_back([&, w] {
      for (size_t i = w; i < texels.size(); i += threads) {
        out[i] = ReferenceIndirect(tris, light, texels[i].position, texels[i].normal, 3, samples,
                                   seed * 1000003ull + i) /
                 kPi;
      }
    });
  }
  for (std::thread& t : pool) t.join();
  return out;
}

// sqrt(Σ |a − b|² / Σ |b|²) over all texels and channels.
double RelativeRmse(const std::vector<glm::vec3>& a, const std::vector<glm::vec3>& b) {
  double num = 0, den = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const glm::dvec3 d = glm::dvec3(a[i]) - glm::dvec3(b[i]);
    num += glm::dot(d, d);
    den += glm::dot(glm::dvec3(b[i]), glm::dvec3(b[i]));
  }
  return den > 0 ? std::sqrt(num / den) : 0.0;
}

TEST(IndirectReferenceTest, CornellBoxMatchesPathTracedIndirect) {
  absl::StatusOr<BakeInput> cornell = testing::ImportForBake(
      std::string(CLOUDGI_SOURCE_DIR) + "/examples/cornell_box/cornell_box.gltf");
  ASSERT_TRUE(cornell.ok()) << cornell.status();
  BakeInput in = std::move(*cornell);
  in.settings.resolution = 32;
  in.settings.indirect_resolution_scale = 0.5f;  // 16² surfels per model
  ASSERT_EQ(in.scene.lights.size(), 1u);
  const Light& l = in.scene.lights.begin()->second;
  ASSERT_EQ(l.type, LightType::kPoint);
  ASSERT_EQ(l.source_size, 0.0f);  // a point: the reference's shadow rays are exact
  const PointLight light{l.position, l.color, l.intensity, l.range};

  in.settings.bounces = 0;
  absl::StatusOr<BakeOutput> b0 = Bake(in, nullptr);
  ASSERT_TRUE(b0.ok()) << b0.status();
  in.settings.bounces = 3;
  absl::StatusOr<BakeOutput> b3 = Bake(in, nullptr);
  ASSERT_TRUE(b3.ok()) << b3.status();

  const std::vector<Tri> tris = WorldTriangles(in);
  const std::vector<std::string> models = {"floor", "back_wall", "tall_box"};
  std::vector<Texel> texels;
  // Texels inside closed geometry (the floor under the boxes: the ray along the normal meets a
  // back face first) are never seen: the reference gives them ~0, the baker's interpolation
  // whatever lies near. Left out.
  for (const Texel& t : PickTexels(in, *b0, *b3, models, 4)) {
    const Hit h = Nearest(tris, t.position + t.normal * 1e-4f, t.normal, 1e30f);
    if (h.tri < 0 || glm::dot(tris[static_cast<size_t>(h.tri)].n, t.normal) < 0.0f)
      texels.push_back(t);
  }
  ASSERT_GE(texels.size(), 100u);

  // Two independent seeds; the reference is their mean, its noise |a − b| / 2 per texel. The
  // ceiling next to the light (0.1 m below it: E ~ 5000 lux against ~15 on the floor) makes the
  // paths' weights heavy-tailed, hence the many samples: 3 · 2^16 per seed for < 1 % noise.
  constexpr int kSamples = 3 << 16;
  const std::vector<glm::vec3> ref_a = Reference(tris, light, texels, kSamples, 1);
  const std::vector<glm::vec3> ref_b = Reference(tris, light, texels, kSamples, 2);
  std::vector<glm::vec3> ref(texels.size()), baked(texels.size()), series(texels.size());
  for (size_t i = 0; i < texels.size(); ++i) {
    const Texel& t = texels[i];
    ref[i] = 0.5f * (ref_a[i] + ref_b[i]);
    const glm::vec3 direct = t.baked0->At(t.x, t.y);
    baked[i] = t.baked3->At(t.x, t.y) - direct;
    const glm::vec3 rho = t.albedo;
    series[i] = direct * (rho + rho * rho + rho * rho * rho);
  }
  // ref_a − ref = (a − b) / 2: the noise of the mean of two seeds.
  const double ref_noise = RelativeRmse(ref_a, ref);
  const double rmse = RelativeRmse(baked, ref);
  const double series_rmse = RelativeRmse(series, ref);
  std::printf(
      "indirect reference: %zu texels, 2 x %d paths each; reference noise %.3f %%; baker relative "
      "RMSE %.2f %%, direct x sum(rho^i) %.2f %%\n",
      texels.size(), kSamples, 100 * ref_noise, 100 * rmse, 100 * series_rmse);
  for (const std::string& name : models) {
    std::vector<glm::vec3> r, b;
    glm::dvec3 sum_r(0.0), sum_b(0.0);
    for (size_t i = 0; i < texels.size(); ++i) {
      if (texels[i].model_id.find(name) == std::string::npos) continue;
      r.push_back(ref[i]), b.push_back(baked[i]);
      sum_r += glm::dvec3(ref[i]), sum_b += glm::dvec3(baked[i]);
      if (getenv("CLOUDGI_DUMP"))
        std::printf("%s %d %d (%.2f %.2f %.2f) ref %.3f baked %.3f direct %.3f\n", name.c_str(),
                    texels[i].x, texels[i].y, texels[i].position.x, texels[i].position.y,
                    texels[i].position.z, ref[i].g, baked[i].g,
                    texels[i].baked0->At(texels[i].x, texels[i].y).g);
    }
    std::printf(
        "  %s: %zu texels, relative RMSE %.2f %%, mean E_ind/pi (rgb) ref (%.3f %.3f %.3f) "
        "baked (%.3f %.3f %.3f)\n",
        name.c_str(), r.size(), 100 * RelativeRmse(b, r), sum_r.r / r.size(), sum_r.g / r.size(),
        sum_r.b / r.size(), sum_b.r / r.size(), sum_b.g / r.size(), sum_b.b / r.size());
  }
  EXPECT_LT(ref_noise, 0.01);
  EXPECT_LE(rmse, 0.10);
  EXPECT_GT(series_rmse, 2.0 * rmse);
}

}  // namespace
}  // namespace cloudgi
