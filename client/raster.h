// A small z-buffered triangle rasteriser for the CPU preview: clip-space triangles in, one
// linear RGB colour per pixel out. Perspective-correct varyings, near-plane clipping, pixel
// centres at (x + 0.5, y + 0.5), row 0 = the top of the image.
#ifndef CLOUDGI_CLIENT_RASTER_H_
#define CLOUDGI_CLIENT_RASTER_H_

#include <functional>
#include <glm/glm.hpp>
#include <optional>
#include <vector>

namespace cloudgi {

struct ClipVertex {
  glm::vec4 clip;     // OpenGL-style clip space (visible depth: -w <= z <= w)
  glm::vec4 varying;  // interpolated perspective-correctly, e.g. (uv0, uv1)
};

// Returns the pixel's colour, or nothing to discard it (alpha mask): then neither colour nor
// depth is written.
using ShadeFn = std::function<std::optional<glm::vec3>(const glm::vec4& varying)>;

class Raster {
 public:
  Raster(int width, int height, glm::vec3 background);

  void DrawTriangle(const ClipVertex& a, const ClipVertex& b, const ClipVertex& c,
                    const ShadeFn& shade);

  int width() const { return width_; }
  int height() const { return height_; }
  const glm::vec3& Pixel(int x, int y) const { return color_[static_cast<size_t>(y) * width_ + x]; }

 private:
  struct ScreenVertex {
    glm::vec2 xy;     // pixels
    float depth;      // NDC z, affine in screen space
    float inv_w;      // 1/w
    glm::vec4 var_w;  // varying / w
  };
  ScreenVertex ToScreen(const ClipVertex& v) const;
  void DrawClipped(const ClipVertex& a, const ClipVertex& b, const ClipVertex& c,
                   const ShadeFn& shade);

  int width_;
  int height_;
  std::vector<glm::vec3> color_;
  std::vector<float> depth_;
};

}  // namespace cloudgi

#endif  // CLOUDGI_CLIENT_RASTER_H_
