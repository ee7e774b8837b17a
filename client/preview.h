// The preview: a CPU render of the baked scene (z-buffered rasteriser, client/raster.h) from
// the first glTF camera, or a default view framing the scene. Each pixel shows what an engine
// would draw with the lightmaps: albedo x lightmap (bilinear on TEXCOORD_1) + emission, in
// linear cd/m^2, then exposed from the scene's mean lightmap value, Reinhard tone-mapped and
// sRGB-encoded.
#ifndef CLOUDGI_CLIENT_PREVIEW_H_
#define CLOUDGI_CLIENT_PREVIEW_H_

#include <cstdint>
#include <glm/glm.hpp>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/gltf_import.h"
#include "common/lightmap.h"

namespace cloudgi {

struct PreviewOptions {
  int width = 640;
  int height = 480;  // used when the camera has no aspect ratio of its own
};

struct PreviewImage {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;  // sRGB, row 0 = top
};

// Linear -> sRGB transfer function (IEC 61966-2-1), input clamped to [0, 1].
float LinearToSrgb(float linear);
// Reinhard on an exposed value, sRGB-encoded, rounded to a byte: x' = x*exposure/(1+x*exposure).
uint8_t ToneMapToByte(float linear, float exposure);
// Maps the mean luminance of the lightmaps (a white surface's mean radiance) to 0.5 before the
// Reinhard curve, i.e. a third of white. A mean of zero (an unlit scene) gives exposure 1.
float ExposureForMean(float mean_luminance);
// Mean Rec. 709 luminance over every texel of every lightmap; 0 for none.
float MeanLightmapLuminance(const std::map<std::string, Lightmap>& lightmaps);

// Bilinear lookup at TEXCOORD_1 (u, v) with texel centres at ((x+0.5)/w, (y+0.5)/h) and
// clamp-to-edge.
glm::vec3 SampleLightmap(const Lightmap& lm, glm::vec2 uv);

// Renders `scene` lit by `lightmaps` (by model id; a model without one is drawn unlit, i.e.
// emission only).
absl::StatusOr<PreviewImage> RenderPreview(const ImportedScene& scene,
                                           const std::map<std::string, Lightmap>& lightmaps,
                                           const PreviewOptions& options = {});

}  // namespace cloudgi

#endif  // CLOUDGI_CLIENT_PREVIEW_H_
