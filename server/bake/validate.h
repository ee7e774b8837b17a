// Input validation for Bake(): every error is INVALID_ARGUMENT naming the entity and field.
#ifndef CLOUDGI_SERVER_BAKE_VALIDATE_H_
#define CLOUDGI_SERVER_BAKE_VALIDATE_H_

#include "absl/status/status.h"
#include "server/bake/bake.h"

namespace cloudgi {

// Largest super-sampled G-buffer side (samples per axis) a bake may ask for.
inline constexpr int kMaxSamplesPerSide = 8192;

absl::Status ValidateBakeSettings(const BakeSettings& settings);
absl::Status ValidateBakeInput(const BakeInput& input);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_VALIDATE_H_
