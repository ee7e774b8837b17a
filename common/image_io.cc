#include "common/image_io.h"

#include <stb/stb_image.h>

#include <memory>

#include "absl/strings/str_cat.h"

namespace cloudgi {
namespace {

bool IsPng(absl::string_view b) { return b.size() >= 8 && b.substr(0, 8) == "\x89PNG\r\n\x1a\n"; }
bool IsJpeg(absl::string_view b) {
  return b.size() >= 3 && static_cast<uint8_t>(b[0]) == 0xFF &&
         static_cast<uint8_t>(b[1]) == 0xD8 && static_cast<uint8_t>(b[2]) == 0xFF;
}

}  // namespace

absl::StatusOr<Image8> DecodeTexture(absl::string_view bytes, absl::string_view what) {
  if (!IsPng(bytes) && !IsJpeg(bytes)) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": not a PNG or JPEG image"));
  }
  if (bytes.size() > (1u << 30)) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": image over 1 GiB"));
  }
  const auto* data = reinterpret_cast<const stbi_uc*>(bytes.data());
  const int len = static_cast<int>(bytes.size());
  int w = 0, h = 0, comp = 0;
  if (!stbi_info_from_memory(data, len, &w, &h, &comp)) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": unreadable image header (", stbi_failure_reason(), ")"));
  }
  if (w <= 0 || h <= 0 || w > kMaxTextureDim || h > kMaxTextureDim) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": image is ", w, "x", h, ", the limit is ", kMaxTextureDim, " a side"));
  }
  std::unique_ptr<stbi_uc, void (*)(void*)> pixels(
      stbi_load_from_memory(data, len, &w, &h, &comp, 4), stbi_image_free);
  if (!pixels) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": image decode failed (", stbi_failure_reason(), ")"));
  }
  Image8 img{w, h, {}};
  img.rgba.assign(pixels.get(), pixels.get() + size_t{4} * w * h);
  return img;
}

}  // namespace cloudgi
