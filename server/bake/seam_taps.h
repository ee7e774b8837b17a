// What seam detection's measurements and the stitch share (server/bake/seams.cc,
// seam_stitch.cc): the bilinear taps of a point on a seam, in TEXCOORD_1 space of a lightmap
// of known size. Internal to the seams.
#ifndef CLOUDGI_SERVER_BAKE_SEAM_TAPS_H_
#define CLOUDGI_SERVER_BAKE_SEAM_TAPS_H_

#include <algorithm>
#include <array>
#include <cmath>
#include <glm/glm.hpp>
#include <vector>

#include "common/lightmap.h"
#include "server/bake/seams.h"

namespace cloudgi::seam_internal {

struct Tap {
  int index;  // y * width + x
  float weight;
};

// The 2 x 2 texels and weights of a clamp-to-edge bilinear lookup at `uv`.
inline std::array<Tap, 4> BilinearTaps(int w, int h, glm::vec2 uv) {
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
inline std::vector<glm::ivec2> LightmapSides(const std::vector<Lightmap>& lms) {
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

inline bool Usable(const SeamEdge& s, const std::vector<glm::ivec2>& sides) {
  for (const SeamSide* side : {&s.a, &s.b}) {
    if (side->model >= sides.size()) return false;
    if (sides[side->model].x <= 0 || sides[side->model].y <= 0) return false;
  }
  return true;
}

// Sub-texel steps along a seam: 4 per texel of the longer side, at least 4.
inline int StepsFor(const SeamEdge& s, const std::vector<glm::ivec2>& sides) {
  double texels = 0;
  for (const SeamSide* side : {&s.a, &s.b}) {
    const glm::dvec2 d = glm::dvec2(side->uv1 - side->uv0) * glm::dvec2(sides[side->model]);
    texels = std::max(texels, glm::length(d));
  }
  return std::max(4, static_cast<int>(std::ceil(4.0 * texels)));
}

inline glm::vec2 PointOn(const SeamSide& side, int k, int steps) {
  const float t = (static_cast<float>(k) + 0.5f) / static_cast<float>(steps);
  return side.uv0 + (side.uv1 - side.uv0) * t;
}

}  // namespace cloudgi::seam_internal

#endif  // CLOUDGI_SERVER_BAKE_SEAM_TAPS_H_
