// Internal to the indirect stage (indirect.cc, surfels.cc): the passes surfels are made with,
// every surfel of a bake or tile as one set, and how the set is made.
#ifndef CLOUDGI_SERVER_BAKE_SURFEL_SET_H_
#define CLOUDGI_SERVER_BAKE_SURFEL_SET_H_

#include <cstddef>
#include <cstdint>
#include <glm/glm.hpp>
#include <vector>

#include "absl/status/statusor.h"
#include "server/bake/indirect.h"

namespace cloudgi {

struct SurfelPasses {
  const GBufferPass& gbuffer;
  const DirectLightPass& direct;
  TextureCache& textures;
  ShadowMapCache& shadows;
  const SunMaskFn& sun_masks;
};

// Every surfel of a bake, in scene order of models.
struct SurfelSet {
  std::vector<Surfel> surfels;
  std::vector<glm::vec3> direct;  // E_direct, lux
  std::vector<int32_t> models;    // scene-order model index
  std::vector<bool> coarse;       // the receivers of the intermediate bounces
  std::vector<bool> final;        // the receivers of the last bounce (empty: every surfel)

  void Append(const ModelSurfels& m, size_t model) {
    surfels.insert(surfels.end(), m.surfels.begin(), m.surfels.end());
    direct.insert(direct.end(), m.direct.begin(), m.direct.end());
    coarse.insert(coarse.end(), m.coarse.begin(), m.coarse.end());
    models.resize(surfels.size(), static_cast<int32_t>(model));
  }
  void Append(const SurfelSet& other) {
    surfels.insert(surfels.end(), other.surfels.begin(), other.surfels.end());
    direct.insert(direct.end(), other.direct.begin(), other.direct.end());
    coarse.insert(coarse.end(), other.coarse.begin(), other.coarse.end());
    models.insert(models.end(), other.models.begin(), other.models.end());
  }
};

// Bounds of the surfel positions (of `surfels`, non-empty, and `more`), padded so none sits on
// the quantisation cube's far faces.
Bounds SurfelBounds(const std::vector<Surfel>& surfels, const std::vector<Surfel>* more = nullptr);

// Surfels of the models `which` (scene-order indices; empty = all) on rasters of `scale` × each
// model's indirect raster side (never below 4, nor above that side); with `cache`, made once
// and kept there.
absl::StatusOr<SurfelSet> MakeSurfelSet(const gpu::Context& ctx, const SurfelPasses& passes,
                                        const BakeInput& input,
                                        const std::vector<int>& lightmap_sizes,
                                        const std::vector<size_t>& which, float scale,
                                        SurfelCache* cache = nullptr);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_SURFEL_SET_H_
