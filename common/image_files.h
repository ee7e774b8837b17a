// Image files of the client (OpenImageIO): lightmap EXRs and preview PNGs. Kept out of
// common/image_io.h so that the bake worker, which only decodes textures, does not load
// OpenImageIO and its ~250 shared libraries at every start.
#ifndef CLOUDGI_COMMON_IMAGE_FILES_H_
#define CLOUDGI_COMMON_IMAGE_FILES_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/lightmap.h"

namespace cloudgi {

// Writes a lightmap as a linear half-float RGB OpenEXR file (row 0 of the lightmap = the top
// scanline of the file).
absl::Status WriteLightmapExr(const Lightmap& lm, const std::string& path);
// Reads back an EXR written by WriteLightmapExr (tests, tools).
absl::StatusOr<Lightmap> ReadLightmapExr(const std::string& path);
// Writes 8-bit RGB or RGBA (channels 3 or 4) as PNG.
absl::Status WritePng(const std::string& path, int width, int height, int channels,
                      const std::vector<uint8_t>& pixels);

}  // namespace cloudgi

#endif  // CLOUDGI_COMMON_IMAGE_FILES_H_
