// Lightmap G-buffer (design §4 step 2): rasterises one model in TEXCOORD_1 space into RGBA32F
// targets holding world position + coverage, world normal, albedo + alpha and emission.
#ifndef CLOUDGI_SERVER_BAKE_GBUFFER_PASS_H_
#define CLOUDGI_SERVER_BAKE_GBUFFER_PASS_H_

#include <glm/glm.hpp>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/image_io.h"
#include "common/mesh_blob.h"
#include "common/scene.h"
#include "server/gpu/context.h"
#include "server/gpu/pipeline.h"
#include "server/gpu/resources.h"

namespace cloudgi {

// The G-buffer of one model, all width x height RGBA32F, in VK_IMAGE_LAYOUT_GENERAL after Run.
struct GBuffer {
  static constexpr VkFormat kFormat = VK_FORMAT_R32G32B32A32_SFLOAT;
  static absl::StatusOr<GBuffer> Create(const gpu::Context& ctx, uint32_t width, uint32_t height);

  gpu::Image position;  // world xyz (m), w = 1 where a triangle covers the sample centre
  gpu::Image normal;    // unit world normal
  gpu::Image albedo;    // linear rgb, alpha
  gpu::Image emission;  // linear rgb (cd/m^2)

  // Where these images sit in the model's whole super-sampled raster: big lightmaps are baked
  // in chunks of at most kChunkSamples² samples, so no image or buffer grows with the lightmap
  // (lavapipe binds at most 128 MiB of storage buffer). Sample (x, y) here is sample
  // origin + (x, y) of a raster of `extent` samples; extent 0 = these images are the raster.
  glm::ivec2 origin{0};
  glm::ivec2 extent{0};
  int supersample = 1;  // samples per texel per axis
};

// Decoded textures uploaded once per bake as R8G8B8A8_SRGB (sampling linearises them), plus a
// 1x1 white texture bound where a material has none.
class TextureCache {
 public:
  static absl::StatusOr<TextureCache> Create(const gpu::Context& ctx);
  // The uploaded texture for `hash` from `textures`, uploading it on first use; white if empty.
  absl::StatusOr<const gpu::Image*> Get(const gpu::Context& ctx, const std::string& hash,
                                        const std::map<std::string, Image8>& textures);
  VkSampler sampler() const { return sampler_.handle(); }
  // Frees the uploaded textures (a warm device's next bake brings its own).
  void Clear() { images_.clear(); }

 private:
  gpu::Sampler sampler_;
  gpu::Image white_;
  std::map<std::string, gpu::Image> images_;
};

class GBufferPass {
 public:
  static absl::StatusOr<GBufferPass> Create(const gpu::Context& ctx);

  // `materials`: one per mesh primitive (nullptr = the default white material).
  absl::Status Run(const gpu::Context& ctx, const Model& model, const MeshData& mesh,
                   const std::vector<const Material*>& materials,
                   const std::map<std::string, Image8>& textures, TextureCache& cache,
                   GBuffer& target) const;

 private:
  // Per-run vertex/uniform buffers and one descriptor set per primitive.
  struct DrawResources {
    gpu::Buffer vertices;
    gpu::Buffer uniforms;
    gpu::DescriptorPool pool;
    std::vector<VkDescriptorSet> sets;
  };
  absl::StatusOr<DrawResources> Prepare(const gpu::Context& ctx, const Model& model,
                                        const MeshData& mesh,
                                        const std::vector<const Material*>& materials,
                                        const std::map<std::string, Image8>& textures,
                                        TextureCache& cache) const;
  void Record(VkCommandBuffer cmd, const MeshData& mesh, const DrawResources& resources,
              const GBuffer& target) const;

  gpu::DescriptorSetLayout layout_;
  gpu::ShaderModule vertex_;
  gpu::ShaderModule fragment_;
  gpu::GraphicsPipeline pipeline_;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_GBUFFER_PASS_H_
