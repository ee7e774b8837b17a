// Seam detection (world-space edge matching) and stitching (a small sparse least-squares solve
// over the texels that the seams' bilinear taps touch), all on the CPU.
#include "server/bake/seams.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <glm/gtc/matrix_inverse.hpp>
#include <map>
#include <tuple>
#include <unordered_map>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/check.h"
#include "common/status_macros.h"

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

struct Tap {
  int index;  // y * width + x
  float weight;
};

// The 2 x 2 texels and weights of a clamp-to-edge bilinear lookup at `uv`.
std::array<Tap, 4> BilinearTaps(int w, int h, glm::vec2 uv) {
  const float fx = uv.x * static_cast<float>(w) - 0.5f, fy = uv.y * static_cast<float>(h) - 0.5f;
  const float bx = std::floor(fx), by = std::floor(fy);
  const float ax = fx - bx, ay = fy - by;
  const int x0 = static_cast<int>(bx), y0 = static_cast<int>(by);
  const auto cx = [w](int x) { return std::clamp(x, 0, w - 1); };
  const auto cy = [h](int y) { return std::clamp(y, 0, h - 1); };
  return {{{cy(y0) * w + cx(x0), (1 - ax) * (1 - ay)},
           {cy(y0) * w + cx(x0 + 1), ax * (1 - ay)},
           {cy(y0 + 1) * w + cx(x0), (1 - ax) * ay},
           {cy(y0 + 1) * w + cx(x0 + 1), ax * ay}}};
}

// Each lightmap's (width, height) in texels, (0, 0) where it holds no texels or not as many as
// its size says: the seams see only the sizes until they solve.
std::vector<glm::ivec2> LightmapSides(const std::vector<Lightmap>& lms) {
  std::vector<glm::ivec2> sides(lms.size(), glm::ivec2(0));
  for (size_t i = 0; i < lms.size(); ++i) {
    const Lightmap& lm = lms[i];
    if (lm.width > 0 && lm.height > 0 &&
        lm.texels.size() == static_cast<size_t>(lm.width) * lm.height * 3) {
      sides[i] = {lm.width, lm.height};
    }
  }
  return sides;
}

bool Usable(const SeamEdge& s, const std::vector<glm::ivec2>& sides) {
  for (const SeamSide* side : {&s.a, &s.b}) {
    if (side->model >= sides.size()) return false;
    if (sides[side->model].x <= 0 || sides[side->model].y <= 0) return false;
  }
  return true;
}

// Sub-texel steps along a seam: 4 per texel of the longer side, at least 4.
int StepsFor(const SeamEdge& s, const std::vector<glm::ivec2>& sides) {
  double texels = 0;
  for (const SeamSide* side : {&s.a, &s.b}) {
    const glm::dvec2 d = glm::dvec2(side->uv1 - side->uv0) * glm::dvec2(sides[side->model]);
    texels = std::max(texels, glm::length(d));
  }
  return std::max(4, static_cast<int>(std::ceil(4.0 * texels)));
}

glm::vec2 PointOn(const SeamSide& side, int k, int steps) {
  const float t = (static_cast<float>(k) + 0.5f) / static_cast<float>(steps);
  return side.uv0 + (side.uv1 - side.uv0) * t;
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
  for (const Tap& t : BilinearTaps(lm.width, lm.height, uv)) {
    sum += t.weight * lm.At(t.index % lm.width, t.index / lm.width);
  }
  return sum;
}

SeamMismatch MeasureSeams(const std::vector<SeamEdge>& seams,
                          const std::vector<Lightmap>& lightmaps) {
  SeamMismatch m;
  double diff = 0, value = 0;
  const std::vector<glm::ivec2> sides = LightmapSides(lightmaps);
  for (const SeamEdge& s : seams) {
    if (!Usable(s, sides)) continue;
    const int steps = StepsFor(s, sides);
    for (int k = 0; k < steps; ++k) {
      const glm::vec3 a = SampleBilinear(lightmaps[s.a.model], PointOn(s.a, k, steps));
      const glm::vec3 b = SampleBilinear(lightmaps[s.b.model], PointOn(s.b, k, steps));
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

namespace {

// The seam equations "sample_a(t) - sample_b(t) = 0" as sparse rows over the unknown texels.
struct SeamSystem {
  std::vector<std::pair<size_t, int>> vars;    // (model, texel index) of each unknown
  std::vector<size_t> row_start;               // rows[r] = entries[row_start[r] .. row_start[r+1])
  std::vector<std::pair<int, float>> entries;  // (unknown, signed bilinear weight)
};

SeamSystem BuildSystem(const std::vector<const SeamEdge*>& seams,
                       const std::vector<glm::ivec2>& sides) {
  SeamSystem sys;
  std::unordered_map<uint64_t, int> var_of;  // lookups only: unknowns are numbered in seam order
  const auto var = [&](size_t model, int texel) {
    const uint64_t key = (static_cast<uint64_t>(model) << 32) | static_cast<uint32_t>(texel);
    const auto [it, inserted] = var_of.emplace(key, static_cast<int>(sys.vars.size()));
    if (inserted) sys.vars.emplace_back(model, texel);
    return it->second;
  };
  for (const SeamEdge* seam : seams) {
    const SeamEdge& s = *seam;
    const int steps = StepsFor(s, sides);
    for (int k = 0; k < steps; ++k) {
      sys.row_start.push_back(sys.entries.size());
      for (const auto& [side, sign] : {std::pair{&s.a, 1.0f}, std::pair{&s.b, -1.0f}}) {
        const glm::ivec2 wh = sides[side->model];
        for (const Tap& t : BilinearTaps(wh.x, wh.y, PointOn(*side, k, steps))) {
          if (t.weight > 0) sys.entries.emplace_back(var(side->model, t.index), sign * t.weight);
        }
      }
    }
  }
  sys.row_start.push_back(sys.entries.size());
  return sys;
}

// out = C^T C v + mu v.
void ApplyNormal(const SeamSystem& sys, double mu, const std::vector<double>& v,
                 std::vector<double>& out) {
  for (size_t i = 0; i < v.size(); ++i) out[i] = mu * v[i];
  for (size_t r = 0; r + 1 < sys.row_start.size(); ++r) {
    double dot = 0;
    for (size_t e = sys.row_start[r]; e < sys.row_start[r + 1]; ++e) {
      dot += sys.entries[e].second * v[sys.entries[e].first];
    }
    for (size_t e = sys.row_start[r]; e < sys.row_start[r + 1]; ++e) {
      out[sys.entries[e].first] += sys.entries[e].second * dot;
    }
  }
}

double Dot(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
  return s;
}

// The smallest change d (regularised by mu) with C (x0 + d) = 0: conjugate gradients on
// (C^T C + mu I) d = -C^T C x0, in a fixed order (deterministic).
// Unknowns with `held[i]` keep d[i] = 0: the operator is projected onto the others.
std::vector<double> SolveChange(const SeamSystem& sys, double mu, const std::vector<double>& x0,
                                const std::vector<bool>& held) {
  const size_t n = x0.size();
  std::vector<double> d(n, 0.0), r(n), p(n), ap(n);
  const auto project = [&](std::vector<double>& v) {
    for (size_t i = 0; i < n; ++i) {
      if (held[i]) v[i] = 0;
    }
  };
  ApplyNormal(sys, 0.0, x0, r);
  for (double& v : r) v = -v;
  project(r);
  p = r;
  double rr = Dot(r, r);
  const double stop = 1e-10 * rr;  // residual 1e-5 of the start: below half precision
  constexpr int kMaxIterations = 2000;
  for (int it = 0; it < kMaxIterations && rr > stop && rr > 0; ++it) {
    ApplyNormal(sys, mu, p, ap);
    project(ap);
    const double pap = Dot(p, ap);
    if (!(pap > 0)) break;
    const double alpha = rr / pap;
    for (size_t i = 0; i < n; ++i) {
      d[i] += alpha * p[i];
      r[i] -= alpha * ap[i];
    }
    const double rr_next = Dot(r, r);
    const double beta = rr_next / rr;
    rr = rr_next;
    for (size_t i = 0; i < n; ++i) p[i] = r[i] + beta * p[i];
  }
  return d;
}

// The usable seams (in seam order) joined into the components of their system before it is
// built: two seams are in one component when their bilinear taps share a texel of one model,
// directly or through others. Each component is in seam order, the components in the order of
// their first seam. Only one model's taps are held at a time, so this costs memory by the seam,
// not by the texel: a world's seams are thousands of small components (a building's faces, a
// street's kerb), and one system of a linked group of models (a city's whole street network)
// held every row of it at once (the 1 km² city's: 25 MiB).
std::vector<std::vector<const SeamEdge*>> SeamComponents(const std::vector<const SeamEdge*>& usable,
                                                         const std::vector<glm::ivec2>& sides) {
  std::vector<uint32_t> parent(usable.size());
  for (uint32_t i = 0; i < parent.size(); ++i) parent[i] = i;
  const auto find = [&parent](uint32_t v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  std::vector<std::vector<uint32_t>> by_model(sides.size());  // the seams with a side on it
  for (uint32_t i = 0; i < usable.size(); ++i) {
    by_model[usable[i]->a.model].push_back(i);
    if (usable[i]->b.model != usable[i]->a.model) by_model[usable[i]->b.model].push_back(i);
  }
  std::vector<std::pair<int, uint32_t>> taps;  // (texel index, seam) on one model
  for (size_t m = 0; m < sides.size(); ++m) {
    if (by_model[m].size() < 2) continue;
    taps.clear();
    for (const uint32_t i : by_model[m]) {
      const SeamEdge& s = *usable[i];
      const int steps = StepsFor(s, sides);
      for (const SeamSide* side : {&s.a, &s.b}) {
        if (side->model != m) continue;
        for (int k = 0; k < steps; ++k) {
          for (const Tap& t : BilinearTaps(sides[m].x, sides[m].y, PointOn(*side, k, steps))) {
            if (t.weight > 0) taps.emplace_back(t.index, i);
          }
        }
      }
    }
    std::sort(taps.begin(), taps.end());
    for (size_t e = 1; e < taps.size(); ++e) {
      if (taps[e].first != taps[e - 1].first) continue;
      const uint32_t a = find(taps[e - 1].second), b = find(taps[e].second);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  }
  std::vector<std::vector<const SeamEdge*>> components;
  std::vector<int> component(usable.size(), -1);  // by root seam
  for (uint32_t i = 0; i < usable.size(); ++i) {
    int& c = component[find(i)];
    if (c < 0) c = static_cast<int>(components.size()), components.emplace_back();
    components[static_cast<size_t>(c)].push_back(usable[i]);
  }
  return components;
}

// The system's connected components (unknowns joined by a shared row), each renumbered in the
// order its unknowns first appear (a system of one component is returned as it is, not copied).
std::vector<SeamSystem> Components(SeamSystem sys) {
  const size_t n = sys.vars.size();
  if (n == 0) return {};
  std::vector<int> parent(n);
  for (size_t i = 0; i < n; ++i) parent[i] = static_cast<int>(i);
  const auto find = [&parent](int v) {
    while (parent[static_cast<size_t>(v)] != v) {
      v = parent[static_cast<size_t>(v)] =
          parent[static_cast<size_t>(parent[static_cast<size_t>(v)])];
    }
    return v;
  };
  const size_t rows = sys.row_start.size() - 1;
  for (size_t r = 0; r < rows; ++r) {
    for (size_t e = sys.row_start[r] + 1; e < sys.row_start[r + 1]; ++e) {
      const int a = find(sys.entries[sys.row_start[r]].first), b = find(sys.entries[e].first);
      if (a != b) parent[static_cast<size_t>(std::max(a, b))] = std::min(a, b);
    }
  }
  std::vector<SeamSystem> out;
  bool one = true;
  for (size_t v = 0; v < n && one; ++v) one = find(static_cast<int>(v)) == find(0);
  if (one) {  // the same rows, unknowns already numbered in order of first appearance
    out.push_back(std::move(sys));
    return out;
  }
  std::vector<int> part(n, -1), local(n, -1);  // by root: component; by unknown: its number there
  for (size_t r = 0; r < rows; ++r) {
    if (sys.row_start[r] == sys.row_start[r + 1]) continue;
    const size_t root = static_cast<size_t>(find(sys.entries[sys.row_start[r]].first));
    if (part[root] < 0) part[root] = static_cast<int>(out.size()), out.emplace_back();
    SeamSystem& c = out[static_cast<size_t>(part[root])];
    c.row_start.push_back(c.entries.size());
    for (size_t e = sys.row_start[r]; e < sys.row_start[r + 1]; ++e) {
      const size_t v = static_cast<size_t>(sys.entries[e].first);
      if (local[v] < 0) local[v] = static_cast<int>(c.vars.size()), c.vars.push_back(sys.vars[v]);
      c.entries.emplace_back(local[v], sys.entries[e].second);
    }
  }
  for (SeamSystem& c : out) c.row_start.push_back(c.entries.size());
  return out;
}

}  // namespace

absl::Status StitchSeamsInOrder(const std::vector<SeamEdge>& seams,
                                const std::vector<glm::ivec2>& sides,
                                const std::vector<int64_t>& rank, const std::vector<bool>* fixed,
                                const SeamLightmapIo& io, SeamsHeld* most_held) {
  const auto is_fixed = [&](size_t model) {
    return fixed && model < fixed->size() && (*fixed)[model];
  };
  std::vector<const SeamEdge*> usable;
  for (const SeamEdge& s : seams) {
    if (Usable(s, sides)) usable.push_back(&s);
  }
  // A component of an incremental bake's reused models only stays as it is: nothing may move.
  struct Work {
    std::vector<const SeamEdge*> seams;
    std::vector<size_t> models;  // sorted, distinct
    int64_t key = 0;             // the highest rank among them
  };
  std::vector<Work> work;
  for (std::vector<const SeamEdge*>& c : SeamComponents(usable, sides)) {
    Work w{std::move(c), {}, 0};
    bool any_free = false;
    for (const SeamEdge* s : w.seams) {
      for (const size_t m : {s->a.model, s->b.model}) {
        w.models.push_back(m);
        any_free |= !is_fixed(m);
      }
    }
    if (!any_free) continue;
    std::sort(w.models.begin(), w.models.end());
    w.models.erase(std::unique(w.models.begin(), w.models.end()), w.models.end());
    for (const size_t m : w.models) w.key = std::max(w.key, m < rank.size() ? rank[m] : 0);
    work.push_back(std::move(w));
  }
  std::stable_sort(work.begin(), work.end(),
                   [](const Work& a, const Work& b) { return a.key < b.key; });
  std::vector<int> pending(sides.size(), 0);  // components still to solve, by model
  for (const Work& w : work) {
    for (const size_t m : w.models) ++pending[m];
  }
  std::map<size_t, Lightmap> open;  // the models loaded and not yet released
  int64_t open_bytes = 0;
  if (most_held) *most_held = {};
  for (const Work& w : work) {
    for (const size_t m : w.models) {
      if (open.count(m)) continue;
      ASSIGN_OR_RETURN(Lightmap lm, io.load(m));
      if (lm.width != sides[m].x || lm.height != sides[m].y ||
          lm.texels.size() != static_cast<size_t>(lm.width) * lm.height * 3) {
        return absl::InternalError(
            absl::StrCat("seams: model ", m, "'s lightmap '", lm.model_id, "' is ", lm.width, "x",
                         lm.height, ", its seams were found for ", sides[m].x, "x", sides[m].y));
      }
      open_bytes += static_cast<int64_t>(lm.texels.size() * sizeof(uint16_t));
      open.emplace(m, std::move(lm));
      if (most_held) {
        most_held->lightmaps = std::max(most_held->lightmaps, open.size());
        most_held->bytes = std::max(most_held->bytes, open_bytes);
      }
    }
    for (const SeamSystem& c : Components(BuildSystem(w.seams, sides))) {
      const size_t n = c.vars.size();
      std::vector<bool> held(n, false);
      for (size_t i = 0; i < n; ++i) held[i] = is_fixed(c.vars[i].first);
      // mu relative to the mean diagonal of the component's C^T C: small enough that the seams
      // close to well under 1%, large enough to keep the system well conditioned and texels
      // near their baked values.
      double mean_diag = 0;
      for (const auto& [v, wt] : c.entries) mean_diag += double(wt) * wt;
      const double mu = 1e-4 * mean_diag / static_cast<double>(n);
      std::vector<glm::vec3> result(n);
      for (int k = 0; k < 3; ++k) {
        std::vector<double> x0(n);
        for (size_t i = 0; i < n; ++i) {
          const Lightmap& lm = open.at(c.vars[i].first);
          const int t = c.vars[i].second;
          x0[i] = lm.At(t % lm.width, t / lm.width)[k];
        }
        const std::vector<double> d = SolveChange(c, mu, x0, held);
        for (size_t i = 0; i < n; ++i)
          result[i][k] = static_cast<float>(std::max(0.0, x0[i] + d[i]));
      }
      for (size_t i = 0; i < n; ++i) {
        if (held[i]) continue;  // exact bits, not a half-float round trip
        Lightmap& lm = open.at(c.vars[i].first);
        const int t = c.vars[i].second;
        lm.Set(t % lm.width, t / lm.width, result[i]);
      }
    }
    for (const size_t m : w.models) {
      if (--pending[m] > 0) continue;
      auto node = open.extract(m);
      open_bytes -= static_cast<int64_t>(node.mapped().texels.size() * sizeof(uint16_t));
      RETURN_IF_ERROR(io.release(m, std::move(node.mapped())));
    }
  }
  return absl::OkStatus();
}

void StitchSeams(const std::vector<SeamEdge>& seams, std::vector<Lightmap>& lightmaps,
                 const std::vector<bool>* fixed) {
  std::vector<int64_t> rank(lightmaps.size());
  for (size_t i = 0; i < rank.size(); ++i) rank[i] = static_cast<int64_t>(i);
  const absl::Status done = StitchSeamsInOrder(
      seams, LightmapSides(lightmaps), rank, fixed,
      {[&](size_t m) -> absl::StatusOr<Lightmap> { return std::move(lightmaps[m]); },
       [&](size_t m, Lightmap lm) {
         lightmaps[m] = std::move(lm);
         return absl::OkStatus();
       }});
  CHECK(done.ok());  // the lightmaps are all here, sized as they say
}

}  // namespace cloudgi
