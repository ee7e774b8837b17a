#include "common/image_files.h"

#include <OpenImageIO/imageio.h>

#include <memory>

#include "absl/strings/str_cat.h"

namespace cloudgi {

absl::Status WriteLightmapExr(const Lightmap& lm, const std::string& path) {
  auto out = OIIO::ImageOutput::create(path);
  if (!out) return absl::InternalError(absl::StrCat(path, ": cannot create EXR writer"));
  OIIO::ImageSpec spec(lm.width, lm.height, 3, OIIO::TypeDesc::HALF);
  spec.attribute("compression", "zip");
  spec.attribute("oiio:ColorSpace", "Linear");
  // OIIO stamps the write time into the EXR header (capDate); an empty DateTime keeps two
  // writes of the same lightmap byte-identical, as design §4 (determinism) asks of the files.
  spec.attribute("DateTime", "");
  if (!out->open(path, spec)) {
    return absl::InternalError(absl::StrCat(path, ": ", out->geterror()));
  }
  if (!out->write_image(OIIO::TypeDesc::HALF, lm.texels.data()) || !out->close()) {
    return absl::InternalError(absl::StrCat(path, ": ", out->geterror()));
  }
  return absl::OkStatus();
}

absl::StatusOr<Lightmap> ReadLightmapExr(const std::string& path) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": ", OIIO::geterror()));
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.nchannels < 3) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": fewer than 3 channels"));
  }
  Lightmap lm{"", spec.width, spec.height, {}};
  lm.texels.resize(size_t{3} * spec.width * spec.height);
  if (!in->read_image(0, 0, 0, 3, OIIO::TypeDesc::HALF, lm.texels.data())) {
    return absl::InternalError(absl::StrCat(path, ": ", in->geterror()));
  }
  return lm;
}

absl::Status WritePng(const std::string& path, int width, int height, int channels,
                      const std::vector<uint8_t>& pixels) {
  auto out = OIIO::ImageOutput::create(path);
  if (!out) return absl::InternalError(absl::StrCat(path, ": cannot create PNG writer"));
  OIIO::ImageSpec spec(width, height, channels, OIIO::TypeDesc::UINT8);
  if (!out->open(path, spec) || !out->write_image(OIIO::TypeDesc::UINT8, pixels.data()) ||
      !out->close()) {
    return absl::InternalError(absl::StrCat(path, ": ", out->geterror()));
  }
  return absl::OkStatus();
}

}  // namespace cloudgi
