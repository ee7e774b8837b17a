#include "server/bake/shadow_cache.h"

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {

int64_t MapBytes(const ShadowPlan& plan) {
  return int64_t{plan.faces} * plan.resolution * plan.resolution * 4;  // R32F
}

}  // namespace

absl::StatusOr<ShadowMapCache> ShadowMapCache::Create(const gpu::Context& ctx,
                                                      const ShadowMapPass& pass, const Scene& scene,
                                                      const CasterGeometry& casters,
                                                      const std::vector<ModelExtent>& extents,
                                                      const std::vector<ShadowPlan>* fitted,
                                                      int64_t capacity) {
  ShadowMapCache c;
  c.ctx_ = &ctx;
  c.pass_ = &pass;
  c.scene_ = &scene;
  c.casters_ = &casters;
  c.extents_ = &extents;
  int64_t sum = 0, largest = 0, smallest = 0;
  const auto add = [&](const ShadowPlan& plan) {
    const int64_t bytes = MapBytes(plan);
    c.bytes_[plan.light_id] = bytes;
    sum += bytes;
    largest = std::max(largest, bytes);
    smallest = smallest == 0 ? bytes : std::min(smallest, bytes);
  };
  if (fitted) {
    for (const ShadowPlan& plan : *fitted) {
      add(plan);
      c.fitted_.emplace(plan.light_id, plan);
    }
    capacity = sum;  // all of them: an untiled bake's maps fit together by their plan
  } else {
    // Planned here only to learn which lights have a map and its size; the plan (its caster
    // list) is made again when the map is rendered, and dropped with it.
    for (const auto& [id, light] : scene.lights) {
      const ShadowPlan plan = PlanShadow(light, extents);
      if (plan.faces > 0) add(plan);
    }
  }
  c.capacity_ = std::max(capacity, largest);
  // No more maps can be resident than the smallest fit.
  const size_t slots = smallest > 0
                           ? static_cast<size_t>(std::min<int64_t>(
                                 static_cast<int64_t>(c.bytes_.size()), c.capacity_ / smallest))
                           : 0;
  c.slots_.resize(slots);
  ASSIGN_OR_RETURN(c.views_,
                   gpu::Buffer::Create(ctx, std::max<size_t>(1, slots) * sizeof(GpuShadowView),
                                       VK_BUFFER_USAGE_STORAGE_BUFFER_BIT));
  return c;
}

absl::StatusOr<int> ShadowMapCache::Pin(const std::string& light) {
  if (auto it = resident_.find(light); it != resident_.end()) {
    Slot& slot = slots_[static_cast<size_t>(it->second)];
    slot.pinned = true;
    slot.used = ++clock_;
    return it->second;
  }
  const auto known = bytes_.find(light);
  if (known == bytes_.end()) {
    return absl::InternalError(absl::StrCat("light '", light, "' has no shadow map"));
  }
  const int64_t bytes = known->second;
  // Evict the least recently used unpinned maps until the new one fits; an evicted image of the
  // new map's extent is rendered into again rather than freed and allocated.
  gpu::Image reuse;
  while (held_ + bytes > capacity_) {
    Slot* victim = nullptr;
    for (Slot& s : slots_) {
      if (!s.light.empty() && !s.pinned && (victim == nullptr || s.used < victim->used))
        victim = &s;
    }
    if (victim == nullptr) return -1;
    if (victim->bytes == bytes && reuse.handle() == VK_NULL_HANDLE)
      reuse = std::move(victim->distance);
    resident_.erase(victim->light);
    held_ -= victim->bytes;
    *victim = Slot();
  }
  const auto free_slot =
      std::find_if(slots_.begin(), slots_.end(), [](const Slot& s) { return s.light.empty(); });
  if (free_slot == slots_.end()) return -1;  // not reached: slots_ counts the smallest maps
  Slot& slot = *free_slot;
  const int index = static_cast<int>(free_slot - slots_.begin());
  auto fitted = fitted_.find(light);
  slot.plan =
      fitted != fitted_.end() ? fitted->second : PlanShadow(scene_->lights.at(light), *extents_);
  slot.key = pass_->KeyOf(*scene_, slot.plan, *casters_);
  slot.distance = std::move(reuse);
  RETURN_IF_ERROR(pass_->RenderMap(*ctx_, *scene_, *casters_, slot.plan, slot.key, &slot.distance,
                                   &depth_, &batch_));
  views_.Upload(&slot.plan.view, sizeof(GpuShadowView),
                static_cast<size_t>(index) * sizeof(GpuShadowView));
  slot.light = light;
  slot.bytes = bytes;
  slot.used = ++clock_;
  slot.pinned = true;
  resident_[light] = index;
  held_ += bytes;
  peak_ = std::max(peak_, held_);
  ++renders_;
  return index;
}

void ShadowMapCache::Unpin() {
  for (Slot& s : slots_) s.pinned = false;
}

void ShadowMapCache::Evict() {
  for (Slot& s : slots_) {
    if (s.light.empty() || s.pinned) continue;
    resident_.erase(s.light);
    held_ -= s.bytes;
    s = Slot();
  }
  depth_ = gpu::Image();
}

ShadowMapPass::Maps ShadowMapCache::Release() && {
  ShadowMapPass::Maps out;
  for (auto& [light, index] : resident_) {  // light order, as Render makes them
    Slot& s = slots_[static_cast<size_t>(index)];
    out.by_light[light] = out.maps.size();
    out.maps.push_back({std::move(s.plan), std::move(s.distance), std::move(s.key)});
  }
  resident_.clear();
  slots_.clear();
  held_ = 0;
  return out;
}

}  // namespace cloudgi
