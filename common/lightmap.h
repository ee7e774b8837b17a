// A baked lightmap in its canonical form (design §3-4): the pixel data a lightmap digest covers.
//
// Texels hold E/pi in cd/m^2 (the outgoing radiance of a white Lambertian surface), linear RGB,
// as IEEE half floats. Row 0 is TEXCOORD_1 v = 0 (glTF's top edge); texel (x, y) covers
// u in [x/w, (x+1)/w), v in [y/h, (y+1)/h), sampled at its centre.
//
// Canonical bytes: char[8] "CGILMAP\0", u32 version (=1), u32 width, u32 height,
// u32 channels (=3), u16 texels[height][width][3]. Digest = SHA-256 of these bytes, so an EXR
// encoder change never changes a digest.
#ifndef CLOUDGI_COMMON_LIGHTMAP_H_
#define CLOUDGI_COMMON_LIGHTMAP_H_

#include <cstdint>
#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/digest.h"

namespace cloudgi {

inline constexpr float kMaxHalf = 65504.0f;

struct Lightmap {
  std::string model_id;
  int width = 0;
  int height = 0;
  std::vector<uint16_t> texels;  // half floats, width*height*3

  glm::vec3 At(int x, int y) const;
  void Set(int x, int y, glm::vec3 value);  // clamps to the half range; NaN -> 0
};

uint16_t FloatToHalf(float f);
float HalfToFloat(uint16_t h);

std::string EncodeLightmap(const Lightmap& lm);
// The size of EncodeLightmap's bytes for a lightmap of width x height texels (its digest's size).
int64_t EncodedLightmapBytes(int width, int height);
absl::StatusOr<Lightmap> DecodeLightmap(absl::string_view bytes, absl::string_view model_id);
inline Digest LightmapDigest(const Lightmap& lm) { return DigestOf(EncodeLightmap(lm)); }

}  // namespace cloudgi

#endif  // CLOUDGI_COMMON_LIGHTMAP_H_
