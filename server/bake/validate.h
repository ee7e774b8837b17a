// Input validation for Bake(): every error is INVALID_ARGUMENT naming the entity and field.
#ifndef CLOUDGI_SERVER_BAKE_VALIDATE_H_
#define CLOUDGI_SERVER_BAKE_VALIDATE_H_

#include "absl/status/status.h"
#include "server/bake/bake.h"

namespace cloudgi {

// Largest super-sampled raster side (samples per axis) a bake may ask for: the G-buffer pass
// draws every chunk through a viewport of the whole raster, and 16384 is lavapipe's
// maxViewportDimensions (BakeModel checks the device's own limit too). The images themselves
// are chunks of at most BakeSettings::kChunkSamples per side.
inline constexpr int kMaxSamplesPerSide = 16384;

absl::Status ValidateBakeSettings(const BakeSettings& settings);
absl::Status ValidateBakeInput(const BakeInput& input);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_VALIDATE_H_
