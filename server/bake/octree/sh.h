// Real spherical harmonics for the octree's projected-area and power functions (docs/indirect.md).
//
// Basis: orthonormal real SH over the unit sphere (∫ Y_lm Y_l'm' dω = δ), WITHOUT the
// Condon-Shortley phase, flattened as index l·(l+1)+m. For l ≤ 2 this is the familiar
// polynomial form (Y_1,-1 = 0.4886 y, Y_10 = 0.4886 z, Y_11 = 0.4886 x, ...), which the GPU
// shaders evaluate (server/bake/octree/common.glsl). The generic order exists on the CPU side for
// tests of the truncation error.
#ifndef CLOUDGI_SERVER_BAKE_OCTREE_SH_H_
#define CLOUDGI_SERVER_BAKE_OCTREE_SH_H_

#include <array>
#include <glm/glm.hpp>
#include <vector>

namespace cloudgi {

// The order stored per octree node: l = 0..2, 9 coefficients (see docs/indirect.md for why).
inline constexpr int kShOrder = 2;
inline constexpr int kShCoeffs = (kShOrder + 1) * (kShOrder + 1);

inline constexpr int ShCount(int order) { return (order + 1) * (order + 1); }

// Y_lm(d) for l = 0..2 at unit direction `d`, in the same float arithmetic as the shader.
std::array<float, kShCoeffs> ShEval2(const glm::vec3& d);

// Y_lm(d) for l = 0..order (any order >= 0), in double precision, for unit `d`.
std::vector<double> ShEval(int order, const glm::dvec3& d);

// Zonal factors Â_l: the SH projection of the function d ↦ max(dot(d, n), 0) is
// Â_l · Y_lm(n) (Funk–Hecke); Â_0 = π, Â_1 = 2π/3, Â_2 = π/4, odd l > 1 vanish.
double ClampedCosZonal(int l);
// The same for |dot(d, n)|: 2·Â_l for even l, 0 for odd l.
double AbsCosZonal(int l);

// ||f - f_order||₂ over the sphere for f = max(cos, 0) (clamped = true) or |cos|, by
// Parseval: sqrt(||f||² − Σ_{l ≤ order} (2l+1)/(4π)·Â_l²). Per unit area: scale by A.
double ShTruncationL2(int order, bool clamped);

// A surfel's coefficients (order 2): projected area A·|d·n| and power B·A·max(d·n, 0).
// `power` is indexed [channel * kShCoeffs + k].
void SurfelSh(const glm::vec3& normal, float area, const glm::vec3& radiosity,
              std::array<float, kShCoeffs>* sh_area, std::array<float, 3 * kShCoeffs>* sh_power);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_OCTREE_SH_H_
