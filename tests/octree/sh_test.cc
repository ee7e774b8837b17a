// SH of a surfel vs numerical quadrature, and truncation error vs the Parseval bound.
#include "server/bake/octree/sh.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace cloudgi {
namespace {

constexpr double kPi = std::numbers::pi;

// Midpoint quadrature over (θ, φ): calls visit(d, dω) for steps × 2·steps cells.
template <typename F>
void Integrate(int steps, F visit) {
  const int nt = steps, np = 2 * steps;
  const double dt = kPi / nt, dp = 2.0 * kPi / np;
  for (int i = 0; i < nt; ++i) {
    const double t = (i + 0.5) * dt;
    const double st = std::sin(t), ct = std::cos(t);
    for (int j = 0; j < np; ++j) {
      const double p = (j + 0.5) * dp;
      visit(glm::dvec3(st * std::cos(p), st * std::sin(p), ct), st * dt * dp);
    }
  }
}

TEST(ShTest, GenericMatchesOrderTwoPolynomials) {
  const glm::vec3 d = glm::normalize(glm::vec3(0.3f, -0.5f, 0.81f));
  const std::array<float, kShCoeffs> fast = ShEval2(d);
  const std::vector<double> generic = ShEval(2, glm::dvec3(d));
  for (int k = 0; k < kShCoeffs; ++k) EXPECT_NEAR(fast[k], generic[k], 1e-6) << "k=" << k;
}

TEST(ShTest, BasisIsOrthonormal) {
  constexpr int kOrder = 3, kCount = ShCount(kOrder);
  std::vector<double> gram(kCount * kCount, 0.0);
  Integrate(200, [&](const glm::dvec3& d, double w) {
    const std::vector<double> y = ShEval(kOrder, d);
    for (int a = 0; a < kCount; ++a) {
      for (int b = 0; b < kCount; ++b) gram[a * kCount + b] += w * y[a] * y[b];
    }
  });
  for (int a = 0; a < kCount; ++a) {
    for (int b = 0; b < kCount; ++b) {
      EXPECT_NEAR(gram[a * kCount + b], a == b ? 1.0 : 0.0, 1e-4) << a << "," << b;
    }
  }
}

// The closed form A·Â_l·Y_lm(n) against ∫ A·|d·n| Y_lm dω and ∫ B·A·max(d·n, 0) Y_lm dω.
TEST(ShTest, SurfelCoefficientsMatchQuadrature) {
  const glm::vec3 n = glm::normalize(glm::vec3(0.2f, 0.7f, -0.4f));
  const float area = 0.75f;
  const glm::vec3 b(2.0f, 0.5f, 1.0f);
  std::array<float, kShCoeffs> sh_area;
  std::array<float, 3 * kShCoeffs> sh_power;
  SurfelSh(n, area, b, &sh_area, &sh_power);
  std::vector<double> abs_proj(kShCoeffs, 0.0), clamped_proj(kShCoeffs, 0.0);
  Integrate(1000, [&](const glm::dvec3& d, double weight) {
    const double c = glm::dot(d, glm::dvec3(n));
    const std::vector<double> y = ShEval(2, d);
    for (int k = 0; k < kShCoeffs; ++k) {
      abs_proj[k] += weight * area * std::abs(c) * y[k];
      clamped_proj[k] += weight * area * std::max(0.0, c) * y[k];
    }
  });
  for (int k = 0; k < kShCoeffs; ++k) {
    EXPECT_NEAR(sh_area[k], abs_proj[k], 1e-4) << "area k=" << k;
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(sh_power[c * kShCoeffs + k], b[c] * clamped_proj[k], 1e-4) << "power k=" << k;
    }
  }
}

// RMS over the sphere of f − Σ_{l ≤ order} f_lm Y_lm for f = max(cos, 0) and |cos| about `n`.
double ReconstructionL2(int order, bool clamped, const glm::dvec3& n) {
  const std::vector<double> yn = ShEval(order, n);
  double sq = 0.0;
  Integrate(400, [&](const glm::dvec3& d, double w) {
    const double c = glm::dot(d, n);
    const double f = clamped ? std::max(0.0, c) : std::abs(c);
    const std::vector<double> yd = ShEval(order, d);
    double approx = 0.0;
    for (int l = 0; l <= order; ++l) {
      const double z = clamped ? ClampedCosZonal(l) : AbsCosZonal(l);
      for (int m = -l; m <= l; ++m) approx += z * yn[l * (l + 1) + m] * yd[l * (l + 1) + m];
    }
    sq += w * (f - approx) * (f - approx);
  });
  return std::sqrt(sq);
}

// The truncation bound of order L is exact by Parseval: ||f − f_L||₂ = sqrt(||f||² − Σ f_lm²);
// for order 2 it is 0.128 (8.8% of ||max(cos,0)||₂ = sqrt(2π/3)) and 0.256 for |cos| (12.5% of
// sqrt(4π/3)), per unit area. The measured error must not exceed it (1% quadrature slack) and must
// shrink from order 1 to 2 to 4 (odd orders above 1 add nothing: those zonal factors are 0).
TEST(ShTest, ReconstructionErrorWithinTruncationBoundAndShrinks) {
  const glm::dvec3 n = glm::normalize(glm::dvec3(-0.3, 0.4, 0.6));
  for (const bool clamped : {true, false}) {
    double previous = INFINITY;
    for (const int order : {0, 1, 2, 3, 4}) {
      const double bound = ShTruncationL2(order, clamped);
      const double measured = ReconstructionL2(order, clamped, n);
      EXPECT_LE(measured, bound * 1.01 + 1e-4) << "order " << order << " clamped " << clamped;
      EXPECT_GE(measured, bound * 0.99 - 1e-4) << "order " << order << " clamped " << clamped;
      EXPECT_LE(measured, previous + 1e-6) << "order " << order;
      previous = measured;
    }
    EXPECT_LT(ShTruncationL2(2, clamped), 0.5 * ShTruncationL2(1, clamped));
    EXPECT_LT(ShTruncationL2(4, clamped), ShTruncationL2(2, clamped));
  }
  // The order-2 numbers quoted in docs/indirect.md.
  EXPECT_NEAR(ShTruncationL2(2, true) / std::sqrt(2.0 * kPi / 3.0), 0.0885, 1e-3);
  EXPECT_NEAR(ShTruncationL2(2, false) / std::sqrt(4.0 * kPi / 3.0), 0.125, 1e-3);
}

}  // namespace
}  // namespace cloudgi
