// Seam detection (world-space edge matching) and the seams' mismatch, on the CPU; the stitch is
// in seam_stitch.cc.
#include "server/bake/seams.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <glm/gtc/matrix_inverse.hpp>
#include <map>
#include <tuple>
#include <utility>

#include "common/status_macros.h"
#include "server/bake/seam_taps.h"

namespace cloudgi {

namespace {

// m: the side of FindSeams' regions (square columns over x and z).
constexpr double kSeamRegion = 128.0;

// A TEXCOORD_1 border edge of one triangle, in world space.
struct BorderEdge {
  size_t model;
  uint32_t triangle;
  uint32_t ordinal;    // among its model's border edges, in the order they are found
  glm::dvec3 p0, p1;   // world positions (m)
  glm::vec2 uv0, uv1;  // TEXCOORD_1 at p0, p1
  glm::dvec3 n0, n1;   // unit world shading normals at p0, p1
  glm::dvec3 inward;   // unit, in the triangle's plane, from the edge towards the triangle
  double tol;          // position tolerance (m) of this edge's model
  glm::dvec3 lo, hi;   // bounding box
};

bool InUnitSquare(glm::vec2 uv) { return uv.x >= 0 && uv.x <= 1 && uv.y >= 0 && uv.y <= 1; }

using UvEdgeKey = std::tuple<float, float, float, float>;

// Order-independent key of a UV edge: two triangles sharing it (same UVs, in either direction)
// are UV neighbours, so the edge is no border.
UvEdgeKey KeyOf(glm::vec2 a, glm::vec2 b) {
  if (std::tie(b.x, b.y) < std::tie(a.x, a.y)) std::swap(a, b);
  return {a.x, a.y, b.x, b.y};
}

// The world-space box (lo, hi) of a model's vertices, m.
std::pair<glm::dvec3, glm::dvec3> WorldBox(const MeshData& mesh, const glm::mat4& world) {
  glm::dvec3 lo(1e300), hi(-1e300);
  for (const glm::vec3& p : mesh.positions) {
    const glm::dvec3 w = glm::dvec3(world * glm::vec4(p, 1.0f));
    lo = glm::min(lo, w);
    hi = glm::max(hi, w);
  }
  return {lo, hi};
}

double ModelTolerance(const std::pair<glm::dvec3, glm::dvec3>& box, double relative) {
  return std::max(1e-7, relative * glm::length(box.second - box.first));
}

// Appends the border edges of one model: edges of non-degenerate triangles whose UV segment
// belongs to exactly one triangle, with both UVs inside [0, 1].
void AppendBorderEdges(size_t index, const Model& model, const MeshData& mesh, double relative,
                       std::vector<BorderEdge>* out) {
  if (mesh.uv1.empty()) return;
  const size_t first = out->size();
  const size_t triangles = mesh.indices.size() / 3;
  std::map<UvEdgeKey, int> uses;
  for (size_t t = 0; t < triangles; ++t) {
    for (int k = 0; k < 3; ++k) {
      ++uses[KeyOf(mesh.uv1[mesh.indices[3 * t + k]], mesh.uv1[mesh.indices[3 * t + (k + 1) % 3]])];
    }
  }
  const double tol = ModelTolerance(WorldBox(mesh, model.world), relative);
  const glm::dmat3 normal_matrix = glm::inverseTranspose(glm::dmat3(glm::mat3(model.world)));
  for (size_t t = 0; t < triangles; ++t) {
    const uint32_t* idx = &mesh.indices[3 * t];
    glm::dvec3 p[3];
    for (int k = 0; k < 3; ++k)
      p[k] = glm::dvec3(model.world * glm::vec4(mesh.positions[idx[k]], 1));
    // The G-buffer's face normal: object-space cross product through the normal matrix.
    const glm::dvec3 face = glm::cross(glm::dvec3(mesh.positions[idx[1]] - mesh.positions[idx[0]]),
                                       glm::dvec3(mesh.positions[idx[2]] - mesh.positions[idx[0]]));
    const glm::dvec3 world_face = normal_matrix * face;
    if (!(glm::length(world_face) > 0)) continue;
    for (int k = 0; k < 3; ++k) {
      const uint32_t i0 = idx[k], i1 = idx[(k + 1) % 3], i2 = idx[(k + 2) % 3];
      const glm::vec2 uv0 = mesh.uv1[i0], uv1 = mesh.uv1[i1];
      if (uses[KeyOf(uv0, uv1)] != 1 || !InUnitSquare(uv0) || !InUnitSquare(uv1)) continue;
      BorderEdge e{
          index, static_cast<uint32_t>(t), 0, p[k], p[(k + 1) % 3], uv0, uv1, {}, {}, {}, tol, {},
          {}};
      const glm::dvec3 n_face = glm::normalize(world_face);
      e.n0 = mesh.normals.empty() ? n_face : normal_matrix * glm::dvec3(mesh.normals[i0]);
      e.n1 = mesh.normals.empty() ? n_face : normal_matrix * glm::dvec3(mesh.normals[i1]);
      if (!(glm::length(e.n0) > 0) || !(glm::length(e.n1) > 0)) continue;
      e.n0 = glm::normalize(e.n0);
      e.n1 = glm::normalize(e.n1);
      const glm::dvec3 dir = e.p1 - e.p0;
      const double len2 = glm::dot(dir, dir);
      if (!(len2 > tol * tol)) continue;
      const glm::dvec3 to_third = glm::dvec3(model.world * glm::vec4(mesh.positions[i2], 1)) - e.p0;
      const glm::dvec3 inward = to_third - dir * (glm::dot(to_third, dir) / len2);
      if (!(glm::length(inward) > 0)) continue;
      e.inward = glm::normalize(inward);
      e.lo = glm::min(e.p0, e.p1) - glm::dvec3(tol);
      e.hi = glm::max(e.p0, e.p1) + glm::dvec3(tol);
      e.ordinal = static_cast<uint32_t>(out->size() - first);
      out->push_back(e);
    }
  }
}

// Calls match(i, j) once for every pair i < j of border edges whose bounding boxes share a cell
// of a uniform grid, and for every pair with an edge spanning too many cells (tested against
// every other edge), in no particular order. Nothing per pair is stored: the 1 km² city has
// ~170,000 border edges, and its candidate pairs once took tens of MiB at the bake's end.
template <typename Match>
void ForCandidatePairs(const std::vector<BorderEdge>& edges, const Match& match) {
  if (edges.size() < 2) return;
  // Cells of the median edge length: a few edges per cell where geometry is dense, and long
  // edges (terrain borders) in the `large` list rather than in thousands of cells.
  std::vector<double> lengths;
  for (const BorderEdge& e : edges) lengths.push_back(glm::length(e.p1 - e.p0));
  std::nth_element(lengths.begin(), lengths.begin() + lengths.size() / 2, lengths.end());
  const double cell = std::max(lengths[lengths.size() / 2], 1e-6);
  lengths = {};
  constexpr int64_t kMaxCells = 512;
  struct Entry {
    std::array<int64_t, 3> cell;
    uint32_t edge;
  };
  std::vector<Entry> entries;
  std::vector<std::array<int64_t, 3>> first(edges.size());  // each edge's lowest cell
  std::vector<bool> large(edges.size(), false);
  const auto lowest = [cell](const BorderEdge& e) {
    const glm::dvec3 lo = glm::floor(e.lo / cell);
    return std::array<int64_t, 3>{static_cast<int64_t>(lo.x), static_cast<int64_t>(lo.y),
                                  static_cast<int64_t>(lo.z)};
  };
  for (uint32_t i = 0; i < edges.size(); ++i) {
    first[i] = lowest(edges[i]);
    const glm::dvec3 hi = glm::floor(edges[i].hi / cell);
    const glm::dvec3 span = hi - glm::dvec3(first[i][0], first[i][1], first[i][2]) + 1.0;
    if (span.x * span.y * span.z > kMaxCells) {
      large[i] = true;
      continue;
    }
    for (int64_t x = first[i][0]; x <= static_cast<int64_t>(hi.x); ++x) {
      for (int64_t y = first[i][1]; y <= static_cast<int64_t>(hi.y); ++y) {
        for (int64_t z = first[i][2]; z <= static_cast<int64_t>(hi.z); ++z) {
          entries.push_back({{x, y, z}, i});
        }
      }
    }
  }
  std::sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
    return std::tie(a.cell, a.edge) < std::tie(b.cell, b.edge);
  });
  for (size_t begin = 0; begin < entries.size();) {
    size_t end = begin;
    while (end < entries.size() && entries[end].cell == entries[begin].cell) ++end;
    for (size_t a = begin; a < end; ++a) {
      for (size_t b = a + 1; b < end; ++b) {
        const uint32_t i = entries[a].edge, j = entries[b].edge;
        // A pair shares every cell of its boxes' overlap: it is taken in the overlap's lowest.
        std::array<int64_t, 3> corner;
        for (int k = 0; k < 3; ++k) corner[k] = std::max(first[i][k], first[j][k]);
        if (corner == entries[a].cell) match(i, j);
      }
    }
    begin = end;
  }
  for (uint32_t l = 0; l < edges.size(); ++l) {
    if (!large[l]) continue;
    for (uint32_t i = 0; i < edges.size(); ++i) {
      if (i != l && !(large[i] && i < l)) match(std::min(i, l), std::max(i, l));
    }
  }
}

bool BoxesMeet(const BorderEdge& a, const BorderEdge& b) {
  return glm::all(glm::lessThanEqual(a.lo, b.hi)) && glm::all(glm::lessThanEqual(b.lo, a.hi));
}

// The shared stretch of two border edges on one continuous surface, or false: collinear within
// tolerance, overlapping by more than the tolerance, their triangles on opposite sides, shading
// normals agreeing at both ends of the stretch, and (within one model) different UV segments.
bool MatchEdges(const BorderEdge& p, const BorderEdge& q, double cos_max, SeamEdge* seam) {
  if (p.model == q.model && p.triangle == q.triangle) return false;
  if (!BoxesMeet(p, q)) return false;
  const double tol = std::max(p.tol, q.tol);
  const glm::dvec3 d = p.p1 - p.p0;
  const double len = glm::length(d);
  const glm::dvec3 u = d / len;
  const double t0 = glm::dot(q.p0 - p.p0, u), t1 = glm::dot(q.p1 - p.p0, u);
  if (glm::length(q.p0 - p.p0 - t0 * u) > tol || glm::length(q.p1 - p.p0 - t1 * u) > tol) {
    return false;
  }
  const double s0 = std::max(0.0, std::min(t0, t1)), s1 = std::min(len, std::max(t0, t1));
  if (s1 - s0 <= tol || std::abs(t1 - t0) <= tol) return false;
  // Faces bent by an angle b have inward directions at -cos(b); folded back onto each other
  // (both on one side of the edge) they are no surface. Creases are the normal test's job.
  if (glm::dot(p.inward, q.inward) > 0.5) return false;
  const auto along_p = [&](double s) { return s / len; };
  const auto along_q = [&](double s) { return (s - t0) / (t1 - t0); };
  for (double s : {s0, s1}) {
    const glm::dvec3 np = glm::normalize(glm::mix(p.n0, p.n1, along_p(s)));
    const glm::dvec3 nq = glm::normalize(glm::mix(q.n0, q.n1, along_q(s)));
    if (!(glm::dot(np, nq) > cos_max)) return false;  // a crease: stays sharp
  }
  const auto uv = [](glm::vec2 a, glm::vec2 b, double f) {
    return glm::vec2(glm::dvec2(a) + (glm::dvec2(b) - glm::dvec2(a)) * f);
  };
  seam->a = {p.model, uv(p.uv0, p.uv1, along_p(s0)), uv(p.uv0, p.uv1, along_p(s1))};
  seam->b = {q.model, uv(q.uv0, q.uv1, along_q(s0)), uv(q.uv0, q.uv1, along_q(s1))};
  if (p.model == q.model && glm::length(seam->a.uv0 - seam->b.uv0) < 1e-6f &&
      glm::length(seam->a.uv1 - seam->b.uv1) < 1e-6f) {
    return false;  // the same UV segment: texels already shared
  }
  return true;
}

}  // namespace

absl::StatusOr<std::vector<SeamEdge>> FindSeams(const BakeInput& input,
                                                const SeamOptions& options) {
  const double cos_max =
      std::cos(static_cast<double>(options.max_normal_angle_deg) * 3.14159265358979323846 / 180.0);
  // Square columns of kSeamRegion over x and z: a model's border edges are made in every region
  // its bounds (widened by its tolerance) meet, and a pair of edges is matched only in the lowest
  // region both their boxes meet. So only one region's edges are held at a time, a world's seams
  // take memory by the region, not by the world, and each pair is tested once.
  std::vector<const Model*> models;
  std::map<std::pair<int64_t, int64_t>, std::vector<size_t>> regions;  // (x, z) -> models
  const auto region = [](double v) { return static_cast<int64_t>(std::floor(v / kSeamRegion)); };
  for (const auto& [id, model] : input.scene.models) {
    const size_t index = models.size();
    models.push_back(&model);
    ASSIGN_OR_RETURN(const std::shared_ptr<const MeshData> held, MeshOf(input, model));
    const MeshData& mesh = *held;
    if (mesh.uv1.empty() || mesh.positions.empty()) continue;
    const auto box = WorldBox(mesh, model.world);
    const auto& [lo, hi] = box;
    const double tol = ModelTolerance(box, options.relative_tolerance);
    for (int64_t x = region(lo.x - tol); x <= region(hi.x + tol); ++x) {
      for (int64_t z = region(lo.z - tol); z <= region(hi.z + tol); ++z) {
        regions[{x, z}].push_back(index);
      }
    }
  }
  struct Found {
    size_t model_a, model_b;
    uint32_t ordinal_a, ordinal_b;
    SeamEdge seam;
  };
  std::vector<Found> found;
  std::vector<BorderEdge> edges;
  for (const auto& [at, members] : regions) {
    edges.clear();
    for (const size_t m : members) {
      const Model& model = *models[m];
      ASSIGN_OR_RETURN(const std::shared_ptr<const MeshData> mesh, MeshOf(input, model));
      AppendBorderEdges(m, model, *mesh, options.relative_tolerance, &edges);
    }
    ForCandidatePairs(edges, [&](uint32_t i, uint32_t j) {
      const BorderEdge &p = edges[i], &q = edges[j];
      if (std::max(region(p.lo.x), region(q.lo.x)) != at.first ||
          std::max(region(p.lo.z), region(q.lo.z)) != at.second) {
        return;  // the pair's lowest shared region is another (or their boxes do not meet)
      }
      SeamEdge seam;
      if (MatchEdges(p, q, cos_max, &seam)) {
        found.push_back({p.model, q.model, p.ordinal, q.ordinal, seam});
      }
    });
  }
  // In the order of one list of every model's edges (model, then ordinal), pairs by (i, j).
  std::sort(found.begin(), found.end(), [](const Found& a, const Found& b) {
    return std::tie(a.model_a, a.ordinal_a, a.model_b, a.ordinal_b) <
           std::tie(b.model_a, b.ordinal_a, b.model_b, b.ordinal_b);
  });
  std::vector<SeamEdge> seams;
  seams.reserve(found.size());
  for (const Found& f : found) seams.push_back(f.seam);
  return seams;
}

glm::vec3 SampleBilinear(const Lightmap& lm, glm::vec2 uv) {
  glm::vec3 sum(0.0f);
  for (const seam_internal::Tap& t : seam_internal::BilinearTaps(lm.width, lm.height, uv)) {
    sum += t.weight * lm.At(t.index % lm.width, t.index / lm.width);
  }
  return sum;
}

SeamMismatch MeasureSeams(const std::vector<SeamEdge>& seams,
                          const std::vector<Lightmap>& lightmaps) {
  SeamMismatch m;
  double diff = 0, value = 0;
  const std::vector<glm::ivec2> sides = seam_internal::LightmapSides(lightmaps);
  for (const SeamEdge& s : seams) {
    if (!seam_internal::Usable(s, sides)) continue;
    const int steps = seam_internal::StepsFor(s, sides);
    for (int k = 0; k < steps; ++k) {
      const glm::vec3 a =
          SampleBilinear(lightmaps[s.a.model], seam_internal::PointOn(s.a, k, steps));
      const glm::vec3 b =
          SampleBilinear(lightmaps[s.b.model], seam_internal::PointOn(s.b, k, steps));
      for (int c = 0; c < 3; ++c) {
        diff += std::abs(static_cast<double>(a[c]) - b[c]);
        value += 0.5 * (static_cast<double>(a[c]) + b[c]);
      }
      ++m.samples;
    }
  }
  if (m.samples > 0) {
    m.mean_abs_diff = diff / (3.0 * static_cast<double>(m.samples));
    m.mean_value = value / (3.0 * static_cast<double>(m.samples));
  }
  return m;
}

}  // namespace cloudgi
