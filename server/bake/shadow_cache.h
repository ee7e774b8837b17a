// The point and spot shadow maps of a bake as the direct light pass reads them: rendered when a
// light is first needed, into a pool of at most a fixed number of bytes, the least recently used
// map leaving when a new one does not fit. A map depends only on its plan and the bake's casters
// (shadow_maps.h), so a map rendered again holds the same texels: which maps are resident
// changes the time a bake takes, never its light.
//
// Why: a tile's lamps are as many as reach its models and their margin (a city's interior tile
// reaches twice a corner tile's), and holding all of them at once made the lamp maps the part of
// a tiled bake's peak memory that grew with the world (docs/tiles.md). A pool bounds them by a
// constant; a model needs only the few lamps that reach it.
#ifndef CLOUDGI_SERVER_BAKE_SHADOW_CACHE_H_
#define CLOUDGI_SERVER_BAKE_SHADOW_CACHE_H_

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/scene.h"
#include "server/bake/shadow_maps.h"
#include "server/gpu/context.h"
#include "server/gpu/resources.h"

namespace cloudgi {

// What a tiled bake's pool holds at most (R32F texels): 21 cubes at kMinShadowResolution, and
// never less than the largest map one light can have (a 1024 cube, 24 MiB).
inline constexpr int64_t kShadowPoolBytes = int64_t{32} << 20;

class ShadowMapCache {
 public:
  // Every light of `scene` with a map (a point or spot light that casts shadows and reaches a
  // receiver, PlanShadow over `extents`). With `fitted` (PlanShadowMaps: an untiled bake's
  // maps fitted together into kShadowTexelBudget) those plans and room for all of them;
  // without, each light planned on its own when it is rendered, in at most `capacity` bytes
  // (raised to the largest map). The references must outlive the cache.
  static absl::StatusOr<ShadowMapCache> Create(const gpu::Context& ctx, const ShadowMapPass& pass,
                                               const Scene& scene, const CasterGeometry& casters,
                                               const std::vector<ModelExtent>& extents,
                                               const std::vector<ShadowPlan>* fitted,
                                               int64_t capacity);

  bool Has(const std::string& light) const { return bytes_.count(light) > 0; }

  // The slot holding `light`'s map (Has), rendered there first when it is not resident; the map
  // stays until Unpin. -1: no room without evicting a pinned map (Unpin, then ask again: with
  // nothing pinned every map fits).
  absl::StatusOr<int> Pin(const std::string& light);
  void Unpin();
  // Frees every unpinned map: a stage that reads none (a gather) takes their memory meanwhile.
  void Evict();

  const gpu::Image& map(int slot) const { return slots_[static_cast<size_t>(slot)].distance; }
  const gpu::Buffer& views() const { return views_; }  // GpuShadowView per slot

  int64_t capacity() const { return capacity_; }
  int64_t renders() const { return renders_; }  // maps rendered (or taken from KeepMaps)
  int64_t peak_bytes() const { return peak_; }  // the most held at once

  // The resident maps, keyed as the pass keys them, for ShadowMapPass::Keep.
  ShadowMapPass::Maps Release() &&;

 private:
  struct Slot {
    std::string light;  // empty: free
    ShadowPlan plan;
    std::string key;
    gpu::Image distance;
    int64_t bytes = 0;
    uint64_t used = 0;  // the clock at its last Pin
    bool pinned = false;
  };

  const gpu::Context* ctx_ = nullptr;
  const ShadowMapPass* pass_ = nullptr;
  const Scene* scene_ = nullptr;
  const CasterGeometry* casters_ = nullptr;
  const std::vector<ModelExtent>* extents_ = nullptr;
  std::map<std::string, ShadowPlan> fitted_;  // by light; empty: plan each alone
  std::map<std::string, int64_t> bytes_;      // every light with a map: its R32F bytes
  std::map<std::string, int> resident_;       // light -> slot
  std::vector<Slot> slots_;
  gpu::Buffer views_;
  gpu::Image depth_;   // the depth buffer of the render, kept for the next of its extent
  CasterBatch batch_;  // the render's caster corners, its buffers kept for the next
  int64_t capacity_ = 0, held_ = 0, peak_ = 0, renders_ = 0;
  uint64_t clock_ = 0;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_SHADOW_CACHE_H_
