#include "common/lightmap.h"

#include <cmath>
#include <cstring>
#include <glm/gtc/packing.hpp>

#include "absl/strings/str_cat.h"
#include "common/byte_io.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {
constexpr char kMagic[8] = {'C', 'G', 'I', 'L', 'M', 'A', 'P', '\0'};
constexpr uint32_t kVersion = 1;
constexpr uint32_t kMaxDim = 16384;
}  // namespace

uint16_t FloatToHalf(float f) {
  if (std::isnan(f)) f = 0.0f;
  f = std::fmin(std::fmax(f, -kMaxHalf), kMaxHalf);
  return glm::packHalf1x16(f);
}

float HalfToFloat(uint16_t h) { return glm::unpackHalf1x16(h); }

glm::vec3 Lightmap::At(int x, int y) const {
  const size_t i = (static_cast<size_t>(y) * width + x) * 3;
  return {HalfToFloat(texels[i]), HalfToFloat(texels[i + 1]), HalfToFloat(texels[i + 2])};
}

void Lightmap::Set(int x, int y, glm::vec3 value) {
  const size_t i = (static_cast<size_t>(y) * width + x) * 3;
  for (int c = 0; c < 3; ++c) texels[i + c] = FloatToHalf(value[c]);
}

std::string EncodeLightmap(const Lightmap& lm) {
  ByteWriter w;
  w.PutBytes(kMagic, sizeof(kMagic));
  w.PutU32(kVersion);
  w.PutU32(static_cast<uint32_t>(lm.width));
  w.PutU32(static_cast<uint32_t>(lm.height));
  w.PutU32(3);
  w.PutBytes(lm.texels.data(), lm.texels.size() * sizeof(uint16_t));
  return std::move(w).Take();
}

int64_t EncodedLightmapBytes(int width, int height) {
  return static_cast<int64_t>(sizeof(kMagic) + 4 * sizeof(uint32_t)) +
         int64_t{width} * height * 3 * static_cast<int64_t>(sizeof(uint16_t));
}

absl::StatusOr<Lightmap> DecodeLightmap(absl::string_view bytes, absl::string_view model_id) {
  ByteReader r(bytes);
  char magic[8];
  if (!r.GetBytes(magic, 8).ok() || std::memcmp(magic, kMagic, 8) != 0) {
    return absl::InvalidArgumentError(absl::StrCat("lightmap of ", model_id, ": bad magic"));
  }
  uint32_t version = 0, w = 0, h = 0, channels = 0;
  RETURN_IF_ERROR(r.GetU32(version));
  RETURN_IF_ERROR(r.GetU32(w));
  RETURN_IF_ERROR(r.GetU32(h));
  RETURN_IF_ERROR(r.GetU32(channels));
  if (version != kVersion || channels != 3 || w == 0 || h == 0 || w > kMaxDim || h > kMaxDim ||
      r.remaining() != uint64_t{w} * h * 3 * 2) {
    return absl::InvalidArgumentError(
        absl::StrCat("lightmap of ", model_id, ": bad header (version ", version, ", ", w, "x", h,
                     "x", channels, ", ", r.remaining(), " payload bytes)"));
  }
  Lightmap lm{std::string(model_id), static_cast<int>(w), static_cast<int>(h), {}};
  lm.texels.resize(size_t{w} * h * 3);
  RETURN_IF_ERROR(r.GetBytes(lm.texels.data(), lm.texels.size() * 2));
  return lm;
}

}  // namespace cloudgi
