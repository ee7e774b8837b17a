// Internal to Bake() (bake.cc): the passes one bake creates, one model's bake (G-buffer chunks
// -> [sun masks] -> direct -> [indirect] -> down-sample, then gutter -> read-back), and the
// suns' shadow maps.
#ifndef CLOUDGI_SERVER_BAKE_BAKE_MODEL_H_
#define CLOUDGI_SERVER_BAKE_BAKE_MODEL_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/lightmap.h"
#include "common/scene.h"
#include "server/bake/bake.h"
#include "server/bake/direct_light_pass.h"
#include "server/bake/gbuffer_pass.h"
#include "server/bake/gutter_pass.h"
#include "server/bake/indirect.h"
#include "server/bake/shadow_cache.h"
#include "server/bake/sun_shadow.h"
#include "server/gpu/context.h"

namespace cloudgi {

struct Passes {
  GBufferPass gbuffer;
  DirectLightPass direct;
  DownsamplePass downsample;
  GutterPass gutter;
  ShadowMapPass shadow;
  SunShadowPass sun;
  TextureCache textures;
};

absl::StatusOr<Passes> CreatePasses(const gpu::Context& ctx);

struct WarmDevice::State {
  gpu::Context ctx;
  Passes passes;
};

// The warm-up bake's scene: a ground and a wall lit by a shadowed point light, a shadowed sun
// and a sky, one bounce, so that every pass and kernel of a bake runs once.
BakeInput WarmUpInput();

// Shadow map texels per lightmap texel (per axis): the supersample factor, but at most 2. A map
// finer than twice the texel grid buys nothing after the down-sample (the interleaved PCF taps
// of a texel's 4x4 samples filter it anyway) and would cost 4x the memory and raster time.
float ShadowSamplesPerTexel(const BakeSettings& settings);

// Reports one model's stages as fractions of the whole bake.
struct Reporter {
  const BakeProgressFn& fn;
  size_t index;
  size_t count;
  const std::string& model_id;
  void operator()(const char* stage, double local) const {
    if (fn)
      fn({stage, (static_cast<double>(index) + local) / static_cast<double>(count), model_id});
  }
};

// One model's lightmap (`size` texels a side), with `indirect` added when non-null; texels past
// the half-float range are clamped and counted in a warning.
absl::StatusOr<Lightmap> BakeModel(const gpu::Context& ctx, Passes& passes, const BakeInput& input,
                                   ShadowMapCache& shadows, const std::vector<SunShadowMap>& suns,
                                   const Model& model, int32_t model_index, int size,
                                   const Reporter& report, std::vector<BakeWarning>* warnings,
                                   const IndirectLight* indirect);

// The tiled, CPU-cached shadow map of every sun that casts shadows (design §4.3). The cache
// budget is shared equally by the bake's suns; a sun whose map had to be coarsened says so.
// `only`: render just the blocks those receiver bounds read (SunShadowPass::Render).
absl::StatusOr<std::vector<SunShadowMap>> RenderSuns(
    const gpu::Context& ctx, const Passes& passes, const BakeInput& input,
    const CasterGeometry& casters, const std::vector<ModelExtent>& extents, int64_t cache_bytes,
    bool on_disk, const std::vector<Bounds>* only, std::vector<BakeWarning>* warnings);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_BAKE_MODEL_H_
