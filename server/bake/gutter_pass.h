// Gutter (design §4 step 8): every uncovered texel takes the value of its nearest covered texel,
// found by jump flooding (log2(n) + 1 deterministic steps), so bilinear sampling at island
// borders never reads black.
#ifndef CLOUDGI_SERVER_BAKE_GUTTER_PASS_H_
#define CLOUDGI_SERVER_BAKE_GUTTER_PASS_H_

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "server/gpu/context.h"
#include "server/gpu/pipeline.h"
#include "server/gpu/resources.h"

namespace cloudgi {

class GutterPass {
 public:
  static absl::StatusOr<GutterPass> Create(const gpu::Context& ctx);

  // `radiance` (RGBA32F, w = coverage, GENERAL) -> `result` (same size and format; any layout
  // before, GENERAL after). Covered texels are copied; uncovered ones get their nearest
  // covered texel's rgb and w = 0. With no covered texel at all the result is 0.
  absl::Status Run(const gpu::Context& ctx, absl::string_view what, const gpu::Image& radiance,
                   const gpu::Image& result) const;

 private:
  gpu::DescriptorSetLayout seed_layout_;
  gpu::DescriptorSetLayout jfa_layout_;
  gpu::DescriptorSetLayout resolve_layout_;
  gpu::ShaderModule seed_shader_;
  gpu::ShaderModule jfa_shader_;
  gpu::ShaderModule resolve_shader_;
  gpu::ComputePipeline seed_;
  gpu::ComputePipeline jfa_;
  gpu::ComputePipeline resolve_;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_GUTTER_PASS_H_
