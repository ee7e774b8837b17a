// Texture decoding with limits (server side, untrusted bytes), with stb_image. The EXR and PNG
// files of the client are in common/image_files.h: OpenImageIO pulls in ~250 shared libraries,
// whose loading alone took 0.4 s of every bake worker's start.
#ifndef CLOUDGI_COMMON_IMAGE_IO_H_
#define CLOUDGI_COMMON_IMAGE_IO_H_

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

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

}  // namespace cloudgi

#endif  // CLOUDGI_COMMON_IMAGE_IO_H_
