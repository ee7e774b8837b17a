// Sun (directional light) shadows (issue 3, design §4.3). One scene-wide orthographic map per
// sun covers every caster and receiver seen along the sun's direction; it can be larger than
// one GPU image, so it is rendered in tiles and each tile is read back into a CPU cache
// (R32F: metres along the sun direction below the map's near plane, 1e30 where no caster).
// Per receiver model, a shadow MASK (visibility 0..1 per G-buffer sample, PCSS-soft from the
// sun's angular diameter) is computed from the cache region the model's footprint touches,
// uploaded in chunks no larger than one tile; the lighting pass then reads the mask.
#ifndef CLOUDGI_SERVER_BAKE_SUN_SHADOW_H_
#define CLOUDGI_SERVER_BAKE_SUN_SHADOW_H_

#include <cstdint>
#include <glm/glm.hpp>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/scene.h"
#include "server/bake/gbuffer_pass.h"
#include "server/bake/shadow_maps.h"
#include "server/bake/temp_file.h"
#include "server/gpu/context.h"
#include "server/gpu/pipeline.h"
#include "server/gpu/resources.h"

namespace cloudgi {

// Side (texels) of one rendered tile.
inline constexpr int kSunTileSize = 4096;
// Texels of cache around a mask chunk's core: covers the normal-offset lift plus the widest
// PCF/blocker-search disk (see sun_mask.comp), so every tap of a core sample is uploaded.
inline constexpr int kSunMaskMargin = 80;
// Largest side (texels, core + margins) of one uploaded mask chunk. A chunk is read from the map
// straight into the storage buffer the shader reads (4 bytes a texel, where a host copy, a
// staging buffer and an image had taken 12), so this bounds a mask's own memory at 4 MiB
// (kSunMaskChunkBytes, which the plan counts in every raster): chunks as large as a tile held up to
// 192 MiB, for a G-buffer chunk of 1024² samples at the finest density (four map texels a sample).
// 512 would also split the city's block grounds (~860² texels: 3 MiB at their masks, 8–10 with the
// copies) but cost its 1 km² direct light 9–22 % with every split footprint binned
// (docs/baking.md). The mask reads whole-map texels, so the chunking changes no bit.
inline constexpr int kSunMaskRegion = 1024;
inline constexpr int64_t kSunMaskChunkBytes = int64_t{kSunMaskRegion} * kSunMaskRegion * 4;
// Shadow texels per G-buffer sample (per axis) of the finest receiver. Finer than point/spot
// maps (kShadowOversample): a sample next to a contact (a floor meeting a wall in the wall's
// shadow) is half a sample from the wall, and its lifted lookup must stay over two shadow
// texels from the wall's silhouette edge so no PCF tap reads past it.
inline constexpr double kSunShadowOversample = 4.0;
// Texels of empty map kept around the projected scene bounds.
inline constexpr int kSunMapPad = 2;

// Tests force small tiles (and mask chunks) with this; 0 restores kSunTileSize.
void SetSunTileSizeForTesting(int texels);
int SunTileSize();
// Tests force the largest mask chunk with this; 0 restores kSunMaskRegion.
void SetSunMaskRegionForTesting(int texels);
int SunMaskRegion();

// The orthographic frame of one sun's map. Map texel (i, j) covers
//   u = dot(right, p) in [origin.x + i texel, origin.x + (i + 1) texel), v likewise with up;
// depth (m) = dot(forward, p) - depth_origin, in [0, depth_range] for the whole scene.
struct SunShadowPlan {
  std::string light_id;
  glm::vec3 forward{0, -1, 0};  // unit: the way the light travels
  glm::vec3 right{1, 0, 0}, up{0, 0, 1};
  glm::dvec2 origin{0.0};  // metres, along right / up
  double depth_origin = 0, depth_range = 1;
  double texel = 0;           // metres per shadow texel
  double wanted_texel = 0;    // what the density rule asked for (> texel: reduced to fit memory)
  int width = 0, height = 0;  // texels; 0 = no map (no caster)
  float source_radius = 0;    // half the angular diameter (rad)
  std::vector<uint32_t> casters;  // indices into the ModelExtents planned from (ShadowPlan's)
  // Per caster, its bounds' footprint along (right, up): lo.x, lo.y, hi.x, hi.y (metres). A
  // tile of the map draws only the casters whose footprint meets it.
  std::vector<glm::dvec4> footprints;

  int64_t Bytes() const { return int64_t{width} * height * int64_t{sizeof(float)}; }
  bool Reduced() const { return texel > wanted_texel * 1.0001; }
};

// The plan of `light` (directional, casts_shadows) over `models`, or width == 0 when no model
// casts shadows. Resolution rule: shadow texel = 1 / (kSunShadowOversample x the largest
// G-buffer density of a receiver), i.e. four shadow texels per G-buffer sample of the finest
// receiver; when the map would exceed `cache_bytes` (R32F), the texel grows until it fits.
SunShadowPlan PlanSunShadow(const Light& light, const std::vector<ModelExtent>& models,
                            int64_t cache_bytes);

// One chunk of a mask (SunShadowPass::Mask): the samples whose projection falls in `core` are
// computed from the map texels of `region`, the core and kSunMaskMargin around it (clamped).
struct SunMaskChunk {
  glm::ivec4 core;    // x0, y0, x1, y1 (map texels, exclusive)
  glm::ivec4 region;  // x, y, width, height (map texels)
};
// The chunks covering the footprint of a receiver within `bounds` in `plan`'s map: cores of
// `step` = min(SunTileSize(), SunMaskRegion()) - 2 margins (at least 64) from `origin` to `end`,
// row-major, `columns` x `rows`. No chunks where nothing of the bounds projects into the map.
struct SunMaskGrid {
  glm::ivec2 origin{0}, end{0};  // map texels; end exclusive
  int step = 0, columns = 0, rows = 0;
  std::vector<SunMaskChunk> chunks;
};
SunMaskGrid SunMaskGridFor(const SunShadowPlan& plan, const Bounds& bounds);

// Side (texels) of the blocks a map is rendered in, each alone in its own frame (its texels at
// the viewport's origin of a block-sized image), so that a block's texels are the same bits
// whichever other blocks are rendered with it: an incremental bake renders only the blocks its
// re-baked models' masks read, and takes from the derived-data cache those whose casters did
// not change. SunBlockSize() = min(kSunRegionBlock, SunTileSize()).
inline constexpr int kSunRegionBlock = 512;
int SunBlockSize();
// Blocks recorded in one submission: their R32F + D32 images and one staging buffer hold
// 12 bytes a texel, 12 MiB for 4 blocks of 512^2. A small world's whole map (the 0.06 km²
// city's: 16 blocks) fit in one batch of 16, a large world's filled all 16 of each of its
// batches, with the heap the earlier ones freed beneath: the 1 km² city's sun render peaked at
// 158 MiB against 130. With 4: 119 against 109, in 2.7–3.1 s against 2.6 (1 km²).
inline constexpr int kSunBlockBatch = 4;

// A sun map's texels (R32F, width x height, row j = v; metres, 1e30 = nothing), in blocks of
// kSunRegionBlock^2 that take space only once written (a partial map holds only what its
// receivers read), held in memory, or in an unlinked sparse temporary file when the memory
// budget cannot hold them (issue 5): the file's pages are the kernel's page cache, not the
// bake's resident memory, and a mask reads back only the blocks of its region.
class DepthStore {
 public:
  // Reads 1e30 until written. `on_disk`: in a temporary file under $TMPDIR (else /tmp).
  static absl::StatusOr<DepthStore> Create(int width, int height, bool on_disk);

  // Writes / reads the w x h rectangle at (x, y), rows of w floats packed in `data`.
  absl::Status Write(int x, int y, int w, int h, const float* data);
  absl::Status Read(int x, int y, int w, int h, float* data) const;
  bool on_disk() const { return file_.open(); }
  // Bytes of the blocks written so far.
  int64_t BytesHeld() const;
  size_t Blocks() const { return file_.open() ? on_file_.size() : memory_.size(); }
  // In memory only: moves a whole block (kBlock² floats, row-major) in (false: not taken) or
  // out (empty when not held; the block then reads "nothing").
  bool TakeBlock(size_t index, std::vector<float>* block);
  std::vector<float> ReleaseBlock(size_t index);

 private:
  static constexpr int kBlock = kSunRegionBlock;
  static constexpr size_t kBlockFloats = size_t{kBlock} * kBlock;
  // Calls fn(block index, x, y, w, h) for the part of the rectangle in each block it meets,
  // x and y relative to the block's first texel.
  template <typename Fn>
  absl::Status ForBlocks(int x, int y, int w, int h, Fn fn) const;

  int width_ = 0, height_ = 0, blocks_x_ = 0;
  std::vector<std::vector<float>> memory_;  // per block (row-major, stride kBlock); empty = 1e30
  std::vector<bool> on_file_;               // per block, written to the file
  TempFile file_;
};

struct SunShadowMap {
  SunShadowPlan plan;
  DepthStore depth;
  // Partial maps: per SunBlockSize()² block (row-major), whether it is rendered; empty = all.
  std::vector<bool> rendered;
  // Per kSunRegionBlock² block, the digest its texels were rendered under (empty: none).
  std::vector<std::string> block_keys;
};

// Renders planned sun maps tile by tile into CPU caches, and computes shadow masks from them.
class SunShadowPass {
 public:
  static absl::StatusOr<SunShadowPass> Create(const gpu::Context& ctx);

  // Blocks rendered with `shadow`'s pipeline from `casters`, into a DepthStore in memory or
  // (`on_disk`) in a temporary file. With `only`: just the blocks that the masks of receivers
  // with these world bounds read (RenderRegions adds more later); the rest stays "no caster"
  // and must not be read. With casters.derived: a block is kept there under the digest of the
  // map's frame, the block and the keys of the casters over it, and taken from there by later
  // bakes instead of rendered.
  absl::StatusOr<SunShadowMap> Render(const gpu::Context& ctx, const ShadowMapPass& shadow,
                                      const CasterGeometry& casters, const SunShadowPlan& plan,
                                      bool on_disk = false,
                                      const std::vector<Bounds>* only = nullptr) const;
  // Renders the blocks of a partial `map` that the masks of `receivers` read and it lacks.
  absl::Status RenderRegions(const gpu::Context& ctx, const ShadowMapPass& shadow,
                             const CasterGeometry& casters, SunShadowMap& map,
                             const std::vector<Bounds>& receivers) const;

  // The visibility of the sun for every G-buffer sample of one model: R32F, gbuffer size,
  // GENERAL after (1 where the sample is uncovered or outside the map). `bounds` = the model's
  // world bounds (which cache region to upload); `what` names the model in errors.
  // Keeps up to `max_bytes` of the blocks of a bake's in-memory `maps` (moved out of them) for
  // the next bake on this pass (a warm device): a block whose frame and casters are unchanged
  // is then taken as it is, without a render, a file read or a copy. Replaces what was kept.
  void KeepBlocks(int64_t max_bytes) { keep_bytes_ = max_bytes; }
  void Keep(std::vector<SunShadowMap>& maps) const;
  int64_t kept_taken() const { return kept_taken_; }

  absl::StatusOr<gpu::Image> Mask(const gpu::Context& ctx, absl::string_view what,
                                  const SunShadowMap& map, const Bounds& bounds,
                                  const GBuffer& gbuffer) const;

 private:
  gpu::DescriptorSetLayout layout_;
  // The casters whose footprint meets texels [x0, x0 + w) x [y0, y0 + h) of the map.
  static std::vector<uint32_t> BlockCasters(const SunShadowPlan& plan, int x0, int y0, int w,
                                            int h);
  // Renders (or takes from casters.derived) the listed blocks (row-major indices) of `map`.
  absl::Status RenderBlocks(const gpu::Context& ctx, const ShadowMapPass& shadow,
                            const CasterGeometry& casters, SunShadowMap& map,
                            const std::vector<int>& blocks) const;

  // The mask's pipeline (sun_mask.cc): layout_, shader_, pipeline_ and the stand-ins.
  absl::Status CreateMask(const gpu::Context& ctx);
  gpu::ShaderModule shader_;
  gpu::ComputePipeline pipeline_;
  // Stand-ins for the bindings a dispatch does not read: the binning's region (one texel, "no
  // caster") and the rectangles of an unbinned mask.
  gpu::Buffer no_region_;
  gpu::Buffer no_rects_;
  // Blocks of the last bake by key (Keep). A cache: rendering stays logically const.
  int64_t keep_bytes_ = 0;
  mutable int64_t kept_bytes_held_ = 0, kept_taken_ = 0;
  mutable std::map<std::string, std::vector<float>> kept_;
};

// What a warm device keeps of one bake's sun maps for the next (R32F texels).
inline constexpr int64_t kKeptSunBytes = int64_t{128} << 20;

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_SUN_SHADOW_H_
