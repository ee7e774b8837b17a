#include "server/bake/change_bound.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace cloudgi {
namespace {

constexpr float kPi = 3.14159265358979f;

float DistanceToBox(const glm::vec3& p, const Bounds& b) {
  return glm::length(glm::max(glm::max(b.lo - p, p - b.hi), glm::vec3(0.0f)));
}

// Largest n·(q − p) over the box's corners (a linear function of q: its maximum over the box),
// over the box's nearest distance d: a bound on the cosine towards any point of the box.
float BoxCosine(const glm::vec3& p, const glm::vec3& n, const Bounds& b, float d) {
  float reach = 0;
  for (int c = 0; c < 8; ++c) {
    const glm::vec3 q(c & 1 ? b.hi.x : b.lo.x, c & 2 ? b.hi.y : b.lo.y, c & 4 ? b.hi.z : b.lo.z);
    reach = std::max(reach, glm::dot(n, q - p));
  }
  return std::min(1.0f, reach / d);
}

float Cosine(const glm::vec3& n, const glm::vec3& towards) {
  const float len = glm::length(towards);
  return len > 0 ? std::clamp(glm::dot(n, towards) / len, 0.0f, 1.0f) : 1.0f;
}

}  // namespace

size_t ChangeBound::Add(const glm::vec3& p0, const glm::vec3& n0, const glm::vec3& phi0,
                        const glm::vec3& p1, const glm::vec3& n1, const glm::vec3& phi1) {
  if (phi0 == phi1 && p0 == p1 && n0 == n1) return SIZE_MAX;
  sources_.push_back({p0, n0, p1, n1, phi0, phi1});
  return sources_.size() - 1;
}

void ChangeBound::AddModel(const RecordedModel* before, const RecordedModel* after, bool first) {
  const auto power = [first](const RecordedModel& m, size_t s) {
    const std::vector<glm::vec3>& b = first ? m.radiosity.front() : m.radiosity.back();
    return m.hidden[s] ? glm::vec3(0.0f) : m.surfels[s].area * b[s];
  };
  if (before && before->radiosity.empty()) before = nullptr;
  if (after && after->radiosity.empty()) after = nullptr;
  if (before && after && before->surfels.size() == after->surfels.size()) {
    for (size_t s = 0; s < after->surfels.size(); ++s) {
      const Surfel &a = before->surfels[s], &b = after->surfels[s];
      Add(a.position, a.normal, power(*before, s), b.position, b.normal, power(*after, s));
    }
    return;
  }
  for (const RecordedModel* m : {before, after}) {  // unpaired: Φ on one side only
    for (size_t s = 0; m && s < m->surfels.size(); ++s) {
      const Surfel& x = m->surfels[s];
      Add(x.position, x.normal, power(*m, s), x.position, x.normal, glm::vec3(0.0f));
    }
  }
}

void ChangeBound::Sum::Add(const Source& s, float d0, float c0, float d1, float c1) {
  // As a change of one surfel: its power's change, signed, plus its move, of either sign.
  const float d = std::min(d0, d1), c = std::max(c0, c1);
  if (!(c > 0)) return;
  const double k = 1.0 / (kPi * d * d);
  const float moved = 4.0f * glm::length(s.p1 - s.p0) / d + glm::length(s.n1 - s.n0);
  const double either = MaxChannel(glm::max(s.phi0, s.phi1)) * std::min(2 * c, moved) * k;
  const glm::dvec3 delta = glm::dvec3(s.phi1 - s.phi0) * static_cast<double>(c) * k;
  // As the old surfel gone (a loss) and the new one come (a gain), each at its own distance and
  // cosine: tighter once the move is not small against the distance.
  const glm::dvec3 gone = glm::dvec3(s.phi0) * static_cast<double>(c0 / (kPi * d0 * d0));
  const glm::dvec3 come = glm::dvec3(s.phi1) * static_cast<double>(c1 / (kPi * d1 * d1));
  const auto mass = [](const glm::dvec3& v) { return v.r + v.g + v.b; };
  if (mass(gone) + mass(come) < mass(glm::abs(delta)) + 6 * either) {
    loss_ += gone;
    gain_ += come;
    return;
  }
  unsigned_ += either;
  gain_ += glm::max(delta, glm::dvec3(0.0));
  loss_ += glm::max(-delta, glm::dvec3(0.0));
}

double ChangeBound::Sum::Bound() const {
  const glm::dvec3 worst = glm::max(gain_, loss_);
  return unsigned_ + std::max(worst.r, std::max(worst.g, worst.b));
}

double ChangeBound::AtBox(const Bounds& box) const {
  Sum e;
  for (const Source& s : sources_) {
    const float d0 = DistanceToBox(s.p0, box), d1 = DistanceToBox(s.p1, box);
    if (!(std::min(d0, d1) > 1e-3f)) return std::numeric_limits<double>::infinity();
    e.Add(s, d0, BoxCosine(s.p0, s.n0, box, d0), d1, BoxCosine(s.p1, s.n1, box, d1));
  }
  return e.Bound();
}

double ChangeBound::AtPoint(const glm::vec3& p, const glm::vec3& n, size_t skip) const {
  Sum e;
  for (size_t i = 0; i < sources_.size(); ++i) {
    if (i == skip) continue;
    const Source& s = sources_[i];
    const float d0 = glm::length(p - s.p0), d1 = glm::length(p - s.p1);
    if (!(std::min(d0, d1) > 1e-3f)) return std::numeric_limits<double>::infinity();
    e.Add(s, d0, Cosine(s.n0, p - s.p0) * Cosine(n, s.p0 - p), d1,
          Cosine(s.n1, p - s.p1) * Cosine(n, s.p1 - p));
  }
  return e.Bound();
}

double InterreflectionFactor(const BakeRecord& record) {
  double albedo = 0, area = 0;
  for (const auto& [id, m] : record.models) {
    for (const Surfel& x : m.surfels) albedo += x.area * MaxChannel(x.albedo), area += x.area;
  }
  return 1.0 / (1.0 - std::min(0.9, area > 0 ? albedo / area : 0.0));
}

double IrradianceFloor(const BakeRecord& record) {
  double scene = 0;
  for (const auto& [id, m] : record.models) scene += m.mean_irradiance;
  if (!record.models.empty()) scene /= static_cast<double>(record.models.size());
  return std::max(0.01 * scene, 1e-6);
}

}  // namespace cloudgi
