#include "client/raster.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace cloudgi {
namespace {

// Signed distance to the near plane in clip space (z = -w); >= 0 is in front.
float NearDistance(const ClipVertex& v) { return v.clip.z + v.clip.w; }

ClipVertex Lerp(const ClipVertex& a, const ClipVertex& b, float t) {
  return {a.clip + (b.clip - a.clip) * t, a.varying + (b.varying - a.varying) * t};
}

float Edge(const glm::vec2& a, const glm::vec2& b, const glm::vec2& p) {
  return (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x);
}

}  // namespace

Raster::Raster(int width, int height, glm::vec3 background)
    : width_(width),
      height_(height),
      color_(static_cast<size_t>(width) * height, background),
      depth_(static_cast<size_t>(width) * height, std::numeric_limits<float>::infinity()) {}

void Raster::DrawTriangle(const ClipVertex& a, const ClipVertex& b, const ClipVertex& c,
                          const ShadeFn& shade) {
  // Sutherland-Hodgman against the near plane only: the result is a polygon of 0, 3 or 4
  // vertices. Geometry past the far plane or off screen is harmless (bounding box + depth).
  const ClipVertex in[3] = {a, b, c};
  ClipVertex poly[4];
  int n = 0;
  for (int i = 0; i < 3; ++i) {
    const ClipVertex& p = in[i];
    const ClipVertex& q = in[(i + 1) % 3];
    const float dp = NearDistance(p), dq = NearDistance(q);
    if (dp >= 0) poly[n++] = p;
    if ((dp >= 0) != (dq >= 0)) poly[n++] = Lerp(p, q, dp / (dp - dq));
  }
  if (n < 3) return;
  DrawClipped(poly[0], poly[1], poly[2], shade);
  if (n == 4) DrawClipped(poly[0], poly[2], poly[3], shade);
}

Raster::ScreenVertex Raster::ToScreen(const ClipVertex& v) const {
  // After near clipping w > 0 for perspective (w = -z_view >= znear) and w = 1 for ortho.
  const float inv_w = 1.0f / std::max(v.clip.w, 1e-20f);
  const glm::vec3 ndc = glm::vec3(v.clip) * inv_w;
  return {{(ndc.x * 0.5f + 0.5f) * width_, (0.5f - ndc.y * 0.5f) * height_},
          ndc.z,
          inv_w,
          v.varying * inv_w};
}

void Raster::DrawClipped(const ClipVertex& a, const ClipVertex& b, const ClipVertex& c,
                         const ShadeFn& shade) {
  const ScreenVertex s[3] = {ToScreen(a), ToScreen(b), ToScreen(c)};
  const float area = Edge(s[0].xy, s[1].xy, s[2].xy);
  if (!(std::abs(area) > 1e-12f)) return;  // degenerate (or NaN) in screen space
  const float x0 = std::min({s[0].xy.x, s[1].xy.x, s[2].xy.x});
  const float x1 = std::max({s[0].xy.x, s[1].xy.x, s[2].xy.x});
  const float y0 = std::min({s[0].xy.y, s[1].xy.y, s[2].xy.y});
  const float y1 = std::max({s[0].xy.y, s[1].xy.y, s[2].xy.y});
  const int px0 = std::max(0, static_cast<int>(std::floor(x0)));
  const int px1 = std::min(width_ - 1, static_cast<int>(std::ceil(x1)));
  const int py0 = std::max(0, static_cast<int>(std::floor(y0)));
  const int py1 = std::min(height_ - 1, static_cast<int>(std::ceil(y1)));
  for (int y = py0; y <= py1; ++y) {
    for (int x = px0; x <= px1; ++x) {
      const glm::vec2 p(x + 0.5f, y + 0.5f);
      // Barycentrics; the sign of `area` absorbs the winding (no culling in the preview).
      const float w0 = Edge(s[1].xy, s[2].xy, p) / area;
      const float w1 = Edge(s[2].xy, s[0].xy, p) / area;
      const float w2 = 1.0f - w0 - w1;
      if (w0 < 0 || w1 < 0 || w2 < 0) continue;
      const float depth = w0 * s[0].depth + w1 * s[1].depth + w2 * s[2].depth;
      const size_t idx = static_cast<size_t>(y) * width_ + x;
      if (!(depth < depth_[idx])) continue;
      const float inv_w = w0 * s[0].inv_w + w1 * s[1].inv_w + w2 * s[2].inv_w;
      const glm::vec4 varying = (w0 * s[0].var_w + w1 * s[1].var_w + w2 * s[2].var_w) / inv_w;
      const std::optional<glm::vec3> color = shade(varying);
      if (!color) continue;
      color_[idx] = *color;
      depth_[idx] = depth;
    }
  }
}

}  // namespace cloudgi
