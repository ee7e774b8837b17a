// Image I/O: texture decoding with limits (server side, untrusted bytes), EXR and PNG writing
// (client side).
#ifndef CLOUDGI_COMMON_IMAGE_IO_H_
#define CLOUDGI_COMMON_IMAGE_IO_H_

#include <cstdint>
#include <string>
#include "absl/strings/string_view.h"
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/lightmap.h"

namespace cloudgi {

// An 8-bit RGBA image as stored (texture colour data is sRGB-encoded, alpha linear).
struct Image8 {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgba;  // width*height*4, row 0 = top (= glTF texcoord v = 0)
};

inline constexpr int kMaxTextureDim = 8192;

// Decodes a PNG or JPEG. The header's dimensions are checked against kMaxTextureDim before any
// pixel is decoded; other formats are refused. Errors name `what`.
absl::StatusOr<Image8> DecodeTexture(absl::string_view bytes, absl::string_view what);

// Writes a lightmap as a linear half-float RGB OpenEXR file (row 0 of the lightmap = the top
// scanline of the file).
absl::Status WriteLightmapExr(const Lightmap& lm, const std::string& path);
// Reads back an EXR written by WriteLightmapExr (tests, tools).
absl::StatusOr<Lightmap> ReadLightmapExr(const std::string& path);
// Writes 8-bit RGB or RGBA (channels 3 or 4) as PNG.
absl::Status WritePng(const std::string& path, int width, int height, int channels,
                      const std::vector<uint8_t>& pixels);

}  // namespace cloudgi

#endif  // CLOUDGI_COMMON_IMAGE_IO_H_
