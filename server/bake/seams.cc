// Seam detection (world-space edge matching) and stitching (a small sparse least-squares solve
// over the texels that the seams' bilinear taps touch), all on the CPU.
#include "server/bake/seams.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <glm/gtc/matrix_inverse.hpp>
#include <map>
#include <thread>
#include <tuple>
#include <unordered_map>
#include <utility>

namespace cloudgi {
namespace {

// A TEXCOORD_1 border edge of one triangle, in world space.
struct BorderEdge {
  size_t model;
  uint32_t triangle;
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

double ModelTolerance(const MeshData& mesh, const glm::mat4& world, double relative) {
  glm::dvec3 lo(1e300), hi(-1e300);
  for (const glm::vec3& p : mesh.positions) {
    const glm::dvec3 w = glm::dvec3(world * glm::vec4(p, 1.0f));
    lo = glm::min(lo, w);
    hi = glm::max(hi, w);
  }
  return std::max(1e-7, relative * glm::length(hi - lo));
}

// Appends the border edges of one model: edges of non-degenerate triangles whose UV segment
// belongs to exactly one triangle, with both UVs inside [0, 1].
void AppendBorderEdges(size_t index, const Model& model, const MeshData& mesh, double relative,
                       std::vector<BorderEdge>* out) {
  if (mesh.uv1.empty()) return;
  const size_t triangles = mesh.indices.size() / 3;
  std::map<UvEdgeKey, int> uses;
  for (size_t t = 0; t < triangles; ++t) {
    for (int k = 0; k < 3; ++k) {
      ++uses[KeyOf(mesh.uv1[mesh.indices[3 * t + k]], mesh.uv1[mesh.indices[3 * t + (k + 1) % 3]])];
    }
  }
  const double tol = ModelTolerance(mesh, model.world, relative);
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
          index, static_cast<uint32_t>(t), p[k], p[(k + 1) % 3], uv0, uv1, {}, {}, {}, tol, {}, {}};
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
      out->push_back(e);
    }
  }
}

// Candidate pairs (i < j, sorted, unique) of border edges whose bounding boxes share a cell of
// a uniform grid. Edges spanning too many cells are paired with every edge instead.
std::vector<std::pair<uint32_t, uint32_t>> CandidatePairs(const std::vector<BorderEdge>& edges) {
  std::vector<std::pair<uint32_t, uint32_t>> pairs;
  if (edges.size() < 2) return pairs;
  // Cells of the median edge length: a few edges per cell where geometry is dense, and long
  // edges (terrain borders) in the `large` list rather than in thousands of cells.
  std::vector<double> lengths;
  for (const BorderEdge& e : edges) lengths.push_back(glm::length(e.p1 - e.p0));
  std::nth_element(lengths.begin(), lengths.begin() + lengths.size() / 2, lengths.end());
  const double cell = std::max(lengths[lengths.size() / 2], 1e-6);
  constexpr int64_t kMaxCells = 512;
  std::unordered_map<uint64_t, std::vector<uint32_t>> grid;
  std::vector<uint32_t> large;
  for (uint32_t i = 0; i < edges.size(); ++i) {
    const glm::dvec3 lo = glm::floor(edges[i].lo / cell), hi = glm::floor(edges[i].hi / cell);
    const glm::dvec3 span = hi - lo + 1.0;
    if (span.x * span.y * span.z > kMaxCells) {
      large.push_back(i);
      continue;
    }
    for (int64_t x = static_cast<int64_t>(lo.x); x <= static_cast<int64_t>(hi.x); ++x) {
      for (int64_t y = static_cast<int64_t>(lo.y); y <= static_cast<int64_t>(hi.y); ++y) {
        for (int64_t z = static_cast<int64_t>(lo.z); z <= static_cast<int64_t>(hi.z); ++z) {
          // Hash collisions only add candidates; the pair test is exact.
          const uint64_t key = static_cast<uint64_t>(x) * 0x9E3779B97F4A7C15ull ^
                               static_cast<uint64_t>(y) * 0xC2B2AE3D27D4EB4Full ^
                               static_cast<uint64_t>(z) * 0x165667B19E3779F9ull;
          grid[key].push_back(i);
        }
      }
    }
  }
  for (const auto& [key, members] : grid) {
    for (size_t a = 0; a < members.size(); ++a) {
      for (size_t b = a + 1; b < members.size(); ++b) pairs.emplace_back(members[a], members[b]);
    }
  }
  for (uint32_t l : large) {
    for (uint32_t i = 0; i < edges.size(); ++i) {
      if (i != l) pairs.emplace_back(std::min(i, l), std::max(i, l));
    }
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  return pairs;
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

bool Usable(const SeamEdge& s, const std::vector<Lightmap>& lms) {
  for (const SeamSide* side : {&s.a, &s.b}) {
    if (side->model >= lms.size()) return false;
    const Lightmap& lm = lms[side->model];
    if (lm.width <= 0 || lm.height <= 0 ||
        lm.texels.size() != static_cast<size_t>(lm.width) * lm.height * 3) {
      return false;
    }
  }
  return true;
}

// Sub-texel steps along a seam: 4 per texel of the longer side, at least 4.
int StepsFor(const SeamEdge& s, const std::vector<Lightmap>& lms) {
  double texels = 0;
  for (const SeamSide* side : {&s.a, &s.b}) {
    const Lightmap& lm = lms[side->model];
    const glm::dvec2 d = glm::dvec2(side->uv1 - side->uv0) * glm::dvec2(lm.width, lm.height);
    texels = std::max(texels, glm::length(d));
  }
  return std::max(4, static_cast<int>(std::ceil(4.0 * texels)));
}

glm::vec2 PointOn(const SeamSide& side, int k, int steps) {
  const float t = (static_cast<float>(k) + 0.5f) / static_cast<float>(steps);
  return side.uv0 + (side.uv1 - side.uv0) * t;
}

}  // namespace

std::vector<SeamEdge> FindSeams(const BakeInput& input, const SeamOptions& options) {
  std::vector<BorderEdge> edges;
  size_t index = 0;
  for (const auto& [id, model] : input.scene.models) {
    AppendBorderEdges(index++, model, input.meshes.at(model.mesh.hash), options.relative_tolerance,
                      &edges);
  }
  const double cos_max =
      std::cos(static_cast<double>(options.max_normal_angle_deg) * 3.14159265358979323846 / 180.0);
  std::vector<SeamEdge> seams;
  for (const auto& [i, j] : CandidatePairs(edges)) {
    SeamEdge seam;
    if (MatchEdges(edges[i], edges[j], cos_max, &seam)) seams.push_back(seam);
  }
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
  for (const SeamEdge& s : seams) {
    if (!Usable(s, lightmaps)) continue;
    const int steps = StepsFor(s, lightmaps);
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
  std::vector<std::pair<size_t, int>> vars;     // (model, texel index) of each unknown
  std::vector<size_t> row_start;                // rows[r] = entries[row_start[r] .. row_start[r+1])
  std::vector<std::pair<int, double>> entries;  // (unknown, signed bilinear weight)
};

SeamSystem BuildSystem(const std::vector<SeamEdge>& seams, const std::vector<Lightmap>& lms) {
  SeamSystem sys;
  std::unordered_map<uint64_t, int> var_of;  // lookups only: unknowns are numbered in seam order
  const auto var = [&](size_t model, int texel) {
    const uint64_t key = (static_cast<uint64_t>(model) << 32) | static_cast<uint32_t>(texel);
    const auto [it, inserted] = var_of.emplace(key, static_cast<int>(sys.vars.size()));
    if (inserted) sys.vars.emplace_back(model, texel);
    return it->second;
  };
  for (const SeamEdge& s : seams) {
    if (!Usable(s, lms)) continue;
    const int steps = StepsFor(s, lms);
    for (int k = 0; k < steps; ++k) {
      sys.row_start.push_back(sys.entries.size());
      for (const auto& [side, sign] : {std::pair{&s.a, 1.0}, std::pair{&s.b, -1.0}}) {
        const Lightmap& lm = lms[side->model];
        for (const Tap& t : BilinearTaps(lm.width, lm.height, PointOn(*side, k, steps))) {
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

// The system's connected components (unknowns joined by a shared row), each renumbered in the
// order its unknowns first appear, so a component's system is the same whatever else the scene
// holds. The seams of a world are thousands of small independent groups (a building's faces, a
// street's kerb): solved as one, every CG iteration would sweep them all for as long as the
// slowest needs (the 1 km² city's stitch grew faster than its texels).
std::vector<SeamSystem> Components(const SeamSystem& sys) {
  const size_t n = sys.vars.size();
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

void StitchSeams(const std::vector<SeamEdge>& seams, std::vector<Lightmap>& lightmaps,
                 const std::vector<bool>* fixed) {
  const SeamSystem sys = BuildSystem(seams, lightmaps);
  if (sys.vars.empty()) return;
  const auto is_fixed = [&](size_t model) {
    return fixed && model < fixed->size() && (*fixed)[model];
  };
  // Components are solved on every core, each into its own results (deterministic whatever
  // the threads' order), then written back in order.
  const std::vector<SeamSystem> parts = Components(sys);
  std::vector<std::vector<glm::vec3>> results(parts.size());
  std::vector<std::vector<bool>> held(parts.size());
  std::atomic<size_t> next{0};
  const auto solve = [&] {
    for (size_t j = next++; j < parts.size(); j = next++) {
      const SeamSystem& c = parts[j];
      const size_t m = c.vars.size();
      held[j].assign(m, false);
      bool any_free = false;
      for (size_t i = 0; i < m; ++i)
        held[j][i] = is_fixed(c.vars[i].first), any_free |= !held[j][i];
      if (!any_free) continue;  // an incremental bake's reused models only: nothing may move
      results[j].resize(m);
      // mu relative to the mean diagonal of the component's C^T C: small enough that the seams
      // close to well under 1%, large enough to keep the system well conditioned and texels
      // near their baked values. Per component, so a group of seams closes the same whatever
      // else the scene holds.
      double mean_diag = 0;
      for (const auto& [v, w] : c.entries) mean_diag += w * w;
      const double mu = 1e-4 * mean_diag / static_cast<double>(m);
      for (int k = 0; k < 3; ++k) {
        std::vector<double> x0(m);
        for (size_t i = 0; i < m; ++i) {
          const Lightmap& lm = lightmaps[c.vars[i].first];
          const int t = c.vars[i].second;
          x0[i] = lm.At(t % lm.width, t / lm.width)[k];
        }
        const std::vector<double> d = SolveChange(c, mu, x0, held[j]);
        for (size_t i = 0; i < m; ++i) {
          results[j][i][k] = static_cast<float>(std::max(0.0, x0[i] + d[i]));
        }
      }
    }
  };
  const size_t threads =
      std::min<size_t>({parts.size(), std::max(1u, std::thread::hardware_concurrency()), 8});
  std::vector<std::thread> pool;
  for (size_t t = 1; t < threads; ++t) pool.emplace_back(solve);
  solve();
  for (std::thread& t : pool) t.join();
  for (size_t j = 0; j < parts.size(); ++j) {
    for (size_t i = 0; i < results[j].size(); ++i) {
      if (held[j][i]) continue;  // exact bits, not a half-float round trip
      Lightmap& lm = lightmaps[parts[j].vars[i].first];
      const int t = parts[j].vars[i].second;
      lm.Set(t % lm.width, t / lm.width, results[j][i]);
    }
  }
}

void StitchBakedSeams(const BakeInput& input, BakeOutput& output) {
  if (!input.settings.stitch_seams) return;
  StitchSeams(FindSeams(input), output.lightmaps);
}

}  // namespace cloudgi
