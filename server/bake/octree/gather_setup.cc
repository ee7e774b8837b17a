#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "absl/strings/str_cat.h"
#include "server/bake/octree/gather_internal.h"

namespace cloudgi::gather {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;
// Back-facing over front-facing projected area from which a node counts as seen from outside a
// closed surface (1 for a closed convex one; 0 for an open shell seen from its open side).
constexpr float kClosedBackFraction = 0.8f;

bool Finite(const glm::vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

absl::Status ValidateOptions(const GatherOptions& o) {
  if (o.resolution < 8 || o.resolution > 32 || o.resolution % 8 != 0) {
    return absl::InvalidArgumentError(absl::StrCat("gather option resolution = ", o.resolution,
                                                   ": must be a multiple of 8 in 8..32"));
  }
  if (!(o.max_solid_angle > 0.0f && o.max_solid_angle <= 2.0f * kPi)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "gather option max_solid_angle = ", o.max_solid_angle, ": must be in (0, 2π] sr"));
  }
  if (!(o.min_cosine > 0.0f && o.min_cosine <= 1.0f)) {
    return absl::InvalidArgumentError(
        absl::StrCat("gather option min_cosine = ", o.min_cosine, ": must be in (0, 1]"));
  }
  if (!(o.disk_factor >= 1.0f && o.disk_factor <= 4.0f)) {
    return absl::InvalidArgumentError(
        absl::StrCat("gather option disk_factor = ", o.disk_factor, ": must be in [1, 4]"));
  }
  if (!(o.far_distance >= 0.0f && std::isfinite(o.far_distance))) {
    return absl::InvalidArgumentError(
        absl::StrCat("gather option far_distance = ", o.far_distance, ": must be finite and >= 0"));
  }
  if (!(o.pad_area >= 0.0f && std::isfinite(o.pad_area))) {
    return absl::InvalidArgumentError(
        absl::StrCat("gather option pad_area = ", o.pad_area, ": must be finite and >= 0"));
  }
  if (!(o.offset_factor > 0.0f && o.offset_factor <= 1.0f)) {
    return absl::InvalidArgumentError(
        absl::StrCat("gather option offset_factor = ", o.offset_factor, ": must be in (0, 1]"));
  }
  if (!Finite(o.sky_radiance) ||
      std::min({o.sky_radiance.x, o.sky_radiance.y, o.sky_radiance.z}) < 0) {
    return absl::InvalidArgumentError("gather option sky_radiance: must be finite and >= 0");
  }
  return absl::OkStatus();
}

// The cells j · res + i of a res × res grid in Morton (Z) order of (i, j): any aligned run of
// 4^k cells is a compact square-ish patch, so the GPU's subgroups own compact cones of rays.
std::vector<int> MortonCellOrder(int res) {
  int side = 1;
  while (side < res) side *= 2;
  std::vector<int> out;
  out.reserve(size_t(res) * size_t(res));
  for (int m = 0; m < side * side; ++m) {
    int i = 0, j = 0;
    for (int bit = 0; (1 << bit) < side; ++bit) {
      i |= ((m >> (2 * bit)) & 1) << bit;
      j |= ((m >> (2 * bit + 1)) & 1) << bit;
    }
    if (i < res && j < res) out.push_back(j * res + i);
  }
  return out;
}

}  // namespace

float PadArea(const std::vector<Surfel>& surfels, const GatherOptions& options) {
  if (options.pad_area > 0.0f) return options.pad_area;
  float max_area = 0.0f;
  for (const Surfel& sf : surfels) max_area = std::max(max_area, sf.area);
  return max_area;
}

bool Coherent(const OctreeNode& node) {
  return glm::dot(node.mean_normal, node.mean_normal) >= kCoherentNormal * kCoherentNormal;
}

glm::vec3 ConcentricHemisphere(float u, float v) {
  const float a = 2.0f * u - 1.0f;
  const float b = 2.0f * v - 1.0f;
  float r = 0.0f, phi = 0.0f;
  if (a == 0.0f && b == 0.0f) return glm::vec3(0.0f, 0.0f, 1.0f);
  if (std::abs(a) > std::abs(b)) {
    r = a;
    phi = (kPi / 4.0f) * (b / a);
  } else {
    r = b;
    phi = kPi / 2.0f - (kPi / 4.0f) * (a / b);
  }
  const float x = r * std::cos(phi);
  const float y = r * std::sin(phi);
  return glm::vec3(x, y, std::sqrt(std::max(0.0f, 1.0f - x * x - y * y)));
}

absl::StatusOr<Setup> MakeSetup(const Octree& tree, const std::vector<Surfel>& surfels,
                                const std::vector<Receiver>& receivers,
                                const GatherOptions& options) {
  if (absl::Status s = ValidateOptions(options); !s.ok()) return s;
  if (tree.surfel_order.size() != surfels.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "gather: the octree holds ", tree.surfel_order.size(), " surfels, given ", surfels.size()));
  }
  if (tree.nodes.size() > kMaxGatherNodes) {
    return absl::ResourceExhaustedError(absl::StrCat("gather: ", tree.nodes.size(),
                                                     " octree nodes exceed ", kMaxGatherNodes,
                                                     " per gather; tile the scene further"));
  }
  for (size_t j = 0; j < tree.nodes.size(); ++j) {
    const OctreeNode& node = tree.nodes[j];
    const bool single = node.is_leaf() && node.count == 1;
    if (node.sh == kSurfelSh ? !single : node.sh >= tree.sh.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat("gather: octree node ", j, " has SH ", node.sh, " of ", tree.sh.size()));
    }
  }
  for (size_t i = 0; i < receivers.size(); ++i) {
    const Receiver& r = receivers[i];
    if (!Finite(r.position) || !Finite(r.normal) ||
        std::abs(glm::length(r.normal) - 1.0f) > 1e-3f) {
      return absl::InvalidArgumentError(
          absl::StrCat("gather: receiver ", i, " needs a finite position and a unit normal"));
    }
  }
  Setup s;
  s.resolution = options.resolution;
  s.cells = s.resolution * s.resolution;
  s.patterns = options.jitter ? kJitterPatterns : 1;
  s.disk_factor = options.disk_factor;
  s.max_solid_angle = options.max_solid_angle;
  s.min_cosine = options.min_cosine;
  s.far_d2 = options.far_distance * options.far_distance;
  s.pad = options.disk_factor * std::sqrt(PadArea(surfels, options) / kPi);
  s.offset = options.offset_factor * s.pad;
  s.nodes = &tree.nodes;
  s.sh = &tree.sh;
  std::mt19937 rng(kJitterSeed);
  const auto unit = [&rng] { return float(rng() >> 8) * (1.0f / 16777216.0f); };
  s.dirs.reserve(size_t(s.patterns) * s.cells);
  const std::vector<int> order = MortonCellOrder(s.resolution);
  std::vector<glm::vec4> row_major;
  for (int p = 0; p < s.patterns; ++p) {
    row_major.clear();
    for (int j = 0; j < s.resolution; ++j) {
      for (int i = 0; i < s.resolution; ++i) {
        const float du = options.jitter ? unit() : 0.5f;
        const float dv = options.jitter ? unit() : 0.5f;
        const glm::vec3 d = ConcentricHemisphere((float(i) + du) / float(s.resolution),
                                                 (float(j) + dv) / float(s.resolution));
        row_major.push_back(glm::vec4(glm::normalize(d), 0.0f));
      }
    }
    for (int c : order) s.dirs.push_back(row_major[size_t(c)]);
  }
  s.occlusion = options.occlusion_cull;
  if (s.occlusion) {
    BinCells(&s);
    s.reach = SubtreeReach(tree, surfels, s.disk_factor);
  }
  return s;
}

Frame MakeFrame(const Receiver& r, uint32_t index, const Setup& setup) {
  // Duff et al. 2017, "Building an orthonormal basis, revisited": continuous except at n.z = 0's
  // sign flip, and exact for unit n.
  const glm::vec3 n = r.normal;
  const float sign = std::copysign(1.0f, n.z);
  const float a = -1.0f / (sign + n.z);
  const float b = n.x * n.y * a;
  Frame f;
  f.normal = n;
  f.tangent = glm::vec3(1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x);
  f.bitangent = glm::vec3(b, sign + n.y * n.y * a, -n.y);
  f.origin = r.position + n * setup.offset;
  f.pattern = index % uint32_t(setup.patterns);
  return f;
}

namespace {

// The node's SH: its entry in the tree, or, for a leaf of one surfel, made from that surfel.
const NodeSh& ShOf(const OctreeNode& node, const Setup& s, const std::vector<Surfel>& sorted,
                   NodeSh* made) {
  if (node.sh != kSurfelSh) return (*s.sh)[node.sh];
  *made = SurfelNodeSh(sorted[node.first]);
  return *made;
}

}  // namespace

NodeAction ClassifyNode(const OctreeNode& node, const Frame& f, const Setup& s,
                        const std::vector<Surfel>& sorted) {
  const glm::vec3 c = 0.5f * (node.lo + node.hi) - f.origin;
  const glm::vec3 h = 0.5f * (node.hi - node.lo);
  // Every disk on or behind the tangent plane: nothing of the node is seen. A disk rises
  // r·sin(tilt) above its centre; for a flat node (|mean normal| = 1) the tilt is the angle to
  // the mean normal, so coplanar ground culls at once; spread normals add up to the pad.
  const float m2 = glm::dot(node.mean_normal, node.mean_normal);
  float rise = s.pad;
  if (Coherent(node)) {
    const float c_mn = glm::dot(node.mean_normal, f.normal) / std::sqrt(m2);
    rise *= std::min(
        1.0f, std::sqrt(std::max(0.0f, 1.0f - c_mn * c_mn)) + std::sqrt(std::max(0.0f, 1.0f - m2)));
  }
  if (glm::dot(c, f.normal) + glm::dot(h, glm::abs(f.normal)) + rise <= 0.0f) {
    return NodeAction::kCull;
  }
  const float radius = glm::length(h) + s.pad;
  const float r2 = radius * radius;
  const float d2 = glm::dot(c, c);
  if (d2 <= r2) return NodeAction::kDescend;
  // The node's solid angle (π R² / d², sr); beyond far_distance times the largest cosine to the
  // normal within its bounding cone, cos(θ_c − α) for a centre at θ_c and half-angle
  // α = asin(R / d), but no less than min_cosine (GatherOptions).
  float omega = kPi * r2;  // × d², which the comparisons carry
  if (s.min_cosine < 1.0f && s.far_d2 > 0.0f && d2 >= s.far_d2) {
    const float d = std::sqrt(d2);
    const float cos_c = glm::dot(c, f.normal) / d;
    const float sin_a = radius / d;
    const float cos_a = std::sqrt(std::max(0.0f, 1.0f - sin_a * sin_a));
    omega *= std::clamp(MaxCosineToCap(cos_c, cos_a, sin_a), s.min_cosine, 1.0f);
  }
  if (omega < s.max_solid_angle * kIncoherentShrink * d2) return NodeAction::kAggregate;
  if (omega >= s.max_solid_angle * d2) return NodeAction::kDescend;
  // Beyond far_distance a receiver inside a shell needs a room larger than that around it, and
  // the rim's leak is a few cells (docs/indirect.md): mixed normals take the full limit there.
  if (Coherent(node) || (s.far_d2 > 0.0f && d2 >= s.far_d2)) return NodeAction::kAggregate;
  // Nodes whose normals spread (edges, corners, clutter) become disks facing the receiver, whose
  // outline is only roughly their silhouette: rays near the rim see what lies behind the node.
  // Seen from the open side of a shell (a room's corner from inside: nearly no back faces),
  // behind it is what the shell hides (the sky outside), which must never show: such nodes must
  // be kIncoherentShrink times smaller. Seen from outside a closed surface (a building from the
  // next street: back faces project under the front ones, A_back ≈ A_front), behind it is the
  // scene the receiver sees around it anyway: a small rim error, no leak, so it takes the full
  // limit. Holding every node with a building to the smaller limit sent the cut down to single
  // surfels out to hundreds of metres, so it grew with the world's area (docs/tiles.md).
  const glm::vec3 d = glm::normalize(f.origin - node.mean_position);  // as AggregateElement's
  const std::array<float, kShCoeffs> y = ShEval2(d);
  NodeSh made;
  const NodeSh& sh = ShOf(node, s, sorted, &made);
  float projected = 0.0f;
  for (int k = 0; k < kShCoeffs; ++k) projected += sh.area[k] * y[k];
  const float toward = node.area * glm::dot(node.mean_normal, d);  // A_front − A_back, m²
  const float front = 0.5f * projected + 0.5f * toward, back = 0.5f * projected - 0.5f * toward;
  return projected > 0.0f && back >= kClosedBackFraction * front ? NodeAction::kAggregate
                                                                 : NodeAction::kDescend;
}

bool AggregateElement(const OctreeNode& node, const Frame& f, const Setup& s,
                      const std::vector<Surfel>& sorted, Element* e) {
  const glm::vec3 rel = node.mean_position - f.origin;
  const glm::vec3 d = glm::normalize(-rel);  // from the node towards the receiver
  const std::array<float, kShCoeffs> y = ShEval2(d);
  NodeSh made;
  const NodeSh& sh = ShOf(node, s, sorted, &made);
  float area = 0.0f;
  glm::vec3 power(0.0f);
  for (int k = 0; k < kShCoeffs; ++k) {
    area += sh.area[k] * y[k];
    power.x += sh.power[k] * y[k];
    power.y += sh.power[kShCoeffs + k] * y[k];
    power.z += sh.power[2 * kShCoeffs + k] * y[k];
  }
  if (!(area > 0.0f)) return false;
  // Front-facing projected area max(cos, 0) = (|cos| + cos) / 2: the |cos| part from sh_area,
  // the cos part exactly from Σ A n = area · mean_normal. Power uses the same clamped cosine, so
  // a node of uniform radiosity B shows exactly B/π whatever the SH truncation.
  const float front = 0.5f * area + 0.5f * node.area * glm::dot(node.mean_normal, d);
  // The disk's area, m²: for a node of spread normals, which faces the receiver, its silhouette
  // max(front, back): exact for a flat patch seen from either side and for a closed convex
  // surface, whose back faces project under its front ones (the projected area, front + back,
  // counts those twice). Its radiance spreads the front power over it.
  const float shown = Coherent(node) ? front : std::max(front, area - front);
  e->rel = rel;
  if (Coherent(node)) {  // a nearly flat patch: a disk in its plane, of its area
    e->normal = glm::normalize(node.mean_normal);
    e->r2 = s.disk_factor * s.disk_factor * node.area / kPi;
  } else {
    e->normal = d;
    e->r2 = s.disk_factor * s.disk_factor * shown / kPi;
  }
  e->plane = glm::dot(e->rel, e->normal);
  e->radiance = front > 1e-6f * node.area ? glm::max(power, glm::vec3(0.0f)) / (kPi * shown)
                                          : glm::vec3(0.0f);
  return true;
}

bool SurfelElement(const Surfel& surfel, const Frame& f, const Setup& s, Element* e) {
  const glm::vec3 rel = surfel.position - f.origin;
  const float r2 = s.disk_factor * s.disk_factor * surfel.area / kPi;
  // Culled only when the whole disk is on or below the tangent plane: a disk whose centre is
  // just below still covers grazing rays (else closed rooms leak there).
  const float c_n = glm::dot(surfel.normal, f.normal);
  if (glm::dot(rel, f.normal) + std::sqrt(r2 * std::max(0.0f, 1.0f - c_n * c_n)) <= 0.0f) {
    return false;
  }
  e->rel = rel;
  e->normal = surfel.normal;
  e->r2 = r2;
  e->plane = glm::dot(rel, surfel.normal);
  // Lambertian front side; the back of a surfel is black (it only occludes), marked
  // kBackRadiance so the resolve can count back hits.
  e->radiance = glm::dot(rel, surfel.normal) < 0.0f ? surfel.radiosity / kPi : kBackRadiance;
  return true;
}

void TestDisk(const glm::vec3& w, const Element& e, float* depth, glm::vec3* radiance) {
  const float denom = glm::dot(w, e.normal);
  if (denom == 0.0f) return;
  const float t = e.plane / denom;
  if (!(t > 0.0f && t < *depth)) return;
  const glm::vec3 q = w * t - e.rel;
  if (glm::dot(q, q) > e.r2) return;
  *depth = t;
  *radiance = e.radiance;
}

const std::vector<Surfel>& SortedSurfels(const Octree& tree, const std::vector<Surfel>& surfels,
                                         std::vector<Surfel>* storage) {
  bool identity = true;
  for (size_t i = 0; i < tree.surfel_order.size() && identity; ++i) {
    identity = tree.surfel_order[i] == i;
  }
  if (identity) return surfels;
  storage->resize(surfels.size());
  for (size_t i = 0; i < surfels.size(); ++i) (*storage)[i] = surfels[tree.surfel_order[i]];
  return *storage;
}

}  // namespace cloudgi::gather
