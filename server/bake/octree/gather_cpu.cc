// The CPU reference gather (same cut, element order, cells and sums as the GPU) and the
// brute-force Monte Carlo gather the tests check accuracy against.
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "common/status_macros.h"
#include "server/bake/octree/gather.h"
#include "server/bake/octree/gather_internal.h"

namespace cloudgi {
namespace {

using gather::Element;
using gather::Frame;
using gather::Setup;

constexpr float kPi = std::numbers::pi_v<float>;
constexpr float kInf = std::numeric_limits<float>::infinity();

glm::vec3 ToWorld(const Frame& f, const glm::vec3& d) {
  return f.tangent * d.x + f.bitangent * d.y + f.normal * d.z;
}

}  // namespace

absl::StatusOr<std::vector<glm::vec3>> GatherIrradianceCpu(const Octree& tree,
                                                           const std::vector<Surfel>& surfels,
                                                           const std::vector<Receiver>& receivers,
                                                           const GatherOptions& options,
                                                           std::vector<float>* back_fraction) {
  ASSIGN_OR_RETURN(const Setup s, gather::MakeSetup(tree, surfels, receivers, options));
  std::vector<Surfel> storage;
  const std::vector<Surfel>& sorted = gather::SortedSurfels(tree, surfels, &storage);
  std::vector<glm::vec3> out(receivers.size());
  if (back_fraction) back_fraction->assign(receivers.size(), 0.0f);
  std::vector<Element> cut;
  for (size_t r = 0; r < receivers.size(); ++r) {
    const Frame f = gather::MakeFrame(receivers[r], uint32_t(r), s);
    cut.clear();
    gather::CollectCut(s, sorted, f, &cut);
    glm::vec3 sum(0.0f);
    int back = 0;
    for (int c = 0; c < s.cells; ++c) {
      const glm::vec3 w = ToWorld(f, glm::vec3(s.dirs[size_t(f.pattern) * s.cells + c]));
      float depth = kInf;
      glm::vec3 radiance = options.sky_radiance;
      for (const Element& e : cut) gather::TestDisk(w, e, &depth, &radiance);
      sum += glm::max(radiance, glm::vec3(0.0f));
      back += radiance.x < 0.0f;
    }
    out[r] = sum * (kPi / float(s.cells));
    if (back_fraction) (*back_fraction)[r] = float(back) / float(s.cells);
  }
  return out;
}

absl::StatusOr<std::vector<glm::vec3>> GatherIrradianceMonteCarlo(
    const std::vector<Surfel>& surfels, const std::vector<Receiver>& receivers,
    const GatherOptions& options, int samples, uint32_t seed) {
  if (samples <= 0) return absl::InvalidArgumentError("Monte Carlo gather: samples must be > 0");
  // A flat tree just to reuse MakeSetup's validation and offsets.
  Octree empty;
  empty.surfel_order.resize(surfels.size());
  ASSIGN_OR_RETURN(const Setup s, gather::MakeSetup(empty, surfels, receivers, options));
  std::mt19937 rng(seed);
  const auto unit = [&rng] { return float(rng() >> 8) * (1.0f / 16777216.0f); };
  std::vector<glm::vec3> out(receivers.size());
  for (size_t r = 0; r < receivers.size(); ++r) {
    const Frame f = gather::MakeFrame(receivers[r], uint32_t(r), s);
    std::vector<Element> all;
    Element e;
    for (const Surfel& sf : surfels) {
      if (gather::SurfelElement(sf, f, s, &e)) all.push_back(e);
    }
    glm::dvec3 sum(0.0);
    for (int i = 0; i < samples; ++i) {
      const glm::vec3 w = ToWorld(f, gather::ConcentricHemisphere(unit(), unit()));
      float depth = kInf;
      glm::vec3 radiance = options.sky_radiance;
      for (const Element& el : all) gather::TestDisk(w, el, &depth, &radiance);
      sum += glm::dvec3(glm::max(radiance, glm::vec3(0.0f)));  // back hits are black
    }
    out[r] = glm::vec3(sum * (double(kPi) / samples));
  }
  return out;
}

}  // namespace cloudgi
