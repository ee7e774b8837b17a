#include "server/bake/octree/sh.h"

#include <cmath>
#include <numbers>

#include "common/check.h"

namespace cloudgi {

std::array<float, kShCoeffs> ShEval2(const glm::vec3& d) {
  // Mirrors ShEval2 in server/bake/octree/common.glsl term by term.
  const float x = d.x, y = d.y, z = d.z;
  return {0.282094792f,
          0.488602512f * y,
          0.488602512f * z,
          0.488602512f * x,
          1.092548431f * x * y,
          1.092548431f * y * z,
          0.315391565f * (3.0f * z * z - 1.0f),
          1.092548431f * x * z,
          0.546274215f * (x * x - y * y)};
}

std::vector<double> ShEval(int order, const glm::dvec3& d) {
  CHECK(order >= 0);
  const double pi = std::numbers::pi;
  const double ct = d.z;
  const double st = std::sqrt(std::max(0.0, 1.0 - ct * ct));
  const double phi = std::atan2(d.y, d.x);
  std::vector<double> out(ShCount(order), 0.0);
  // Associated Legendre P_l^m(cos θ) without the Condon-Shortley phase, m outer, l inner.
  double pmm = 1.0;  // P_m^m
  for (int m = 0; m <= order; ++m) {
    if (m > 0) pmm *= (2.0 * m - 1.0) * st;
    double p_prev = 0.0, p = pmm;  // P_{l-1}^m, P_l^m starting at l = m
    for (int l = m; l <= order; ++l) {
      if (l == m + 1) {
        p_prev = p;
        p = ct * (2.0 * m + 1.0) * pmm;
      } else if (l > m + 1) {
        const double next = ((2.0 * l - 1.0) * ct * p - (l + m - 1.0) * p_prev) / (l - m);
        p_prev = p;
        p = next;
      }
      double ratio = 1.0;  // (l-m)! / (l+m)!
      for (int k = l - m + 1; k <= l + m; ++k) ratio /= k;
      const double k_lm = std::sqrt((2.0 * l + 1.0) / (4.0 * pi) * ratio);
      if (m == 0) {
        out[l * (l + 1)] = k_lm * p;
      } else {
        out[l * (l + 1) + m] = std::sqrt(2.0) * k_lm * std::cos(m * phi) * p;
        out[l * (l + 1) - m] = std::sqrt(2.0) * k_lm * std::sin(m * phi) * p;
      }
    }
  }
  return out;
}

double ClampedCosZonal(int l) {
  const double pi = std::numbers::pi;
  if (l == 0) return pi;
  if (l == 1) return 2.0 * pi / 3.0;
  if (l % 2 == 1) return 0.0;
  // Ramamoorthi & Hanrahan (2001), eq. 8: 2π (-1)^(l/2-1) / ((l+2)(l-1)) · C(l, l/2) / 2^l.
  double central = 1.0;  // C(l, l/2) / 2^l, built as Π_{k=1..l/2} (2k-1)/(2k)
  for (int k = 1; k <= l / 2; ++k) central *= (2.0 * k - 1.0) / (2.0 * k);
  const double sign = (l / 2 - 1) % 2 == 0 ? 1.0 : -1.0;
  return 2.0 * pi * sign / ((l + 2.0) * (l - 1.0)) * central;
}

double AbsCosZonal(int l) { return l % 2 == 0 ? 2.0 * ClampedCosZonal(l) : 0.0; }

double ShTruncationL2(int order, bool clamped) {
  const double pi = std::numbers::pi;
  double residual = clamped ? 2.0 * pi / 3.0 : 4.0 * pi / 3.0;  // ∫ f² dω
  for (int l = 0; l <= order; ++l) {
    const double a = clamped ? ClampedCosZonal(l) : AbsCosZonal(l);
    residual -= (2.0 * l + 1.0) / (4.0 * pi) * a * a;
  }
  return std::sqrt(std::max(0.0, residual));
}

void SurfelSh(const glm::vec3& normal, float area, const glm::vec3& radiosity,
              std::array<float, kShCoeffs>* sh_area, std::array<float, 3 * kShCoeffs>* sh_power) {
  // Zonal factors as float constants, the same literals as common.glsl.
  constexpr float kAbs[3] = {6.283185307f, 0.0f, 1.570796327f};              // 2π, 0, π/2
  constexpr float kClamped[3] = {3.141592654f, 2.094395102f, 0.785398163f};  // π, 2π/3, π/4
  const std::array<float, kShCoeffs> y = ShEval2(normal);
  for (int k = 0; k < kShCoeffs; ++k) {
    const int l = k == 0 ? 0 : (k < 4 ? 1 : 2);
    (*sh_area)[k] = area * kAbs[l] * y[k];
    const float w = area * kClamped[l] * y[k];
    for (int c = 0; c < 3; ++c) (*sh_power)[c * kShCoeffs + k] = radiosity[c] * w;
  }
}

}  // namespace cloudgi
