// Seam stitching: a small sparse least-squares solve over the texels that the seams' bilinear
// taps touch, one connected component of seams at a time, on the CPU (server/bake/seams.h).
#include <algorithm>
#include <cstdint>
#include <map>
#include <unordered_map>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/check.h"
#include "common/status_macros.h"
#include "server/bake/seam_taps.h"
#include "server/bake/seams.h"

namespace cloudgi {

using seam_internal::BilinearTaps;
using seam_internal::LightmapSides;
using seam_internal::PointOn;
using seam_internal::StepsFor;
using seam_internal::Tap;
using seam_internal::Usable;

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
