// The Vulkan instance, the chosen physical device, its logical device, one queue and a command
// pool (design §7). The only owner of those handles; every other gpu object borrows the device
// and must be destroyed before its Context.
#ifndef CLOUDGI_SERVER_GPU_CONTEXT_H_
#define CLOUDGI_SERVER_GPU_CONTEXT_H_

#include <vulkan/vulkan.h>

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace cloudgi::gpu {

// What device choice needs to know about one physical device (kept separate from Vulkan so the
// rule can be tested without a driver).
struct DeviceCandidate {
  std::string name;
  VkPhysicalDeviceType type = VK_PHYSICAL_DEVICE_TYPE_OTHER;
  bool usable =
      false;  // Vulkan 1.3 + dynamic rendering + synchronization2 + graphics/compute queue
};

// Picks a device index: `override_spec` (CLOUDGI_VK_DEVICE: a decimal index or a substring of
// the device name) wins when non-empty; otherwise the first usable device of the best type,
// discrete > integrated > virtual > CPU > other. UNAVAILABLE when nothing fits, including an
// override that names no usable device (design §3: no Vulkan device is UNAVAILABLE).
absl::StatusOr<int> ChooseDevice(const std::vector<DeviceCandidate>& devices,
                                 absl::string_view override_spec);

class Context {
 public:
  // Opens the device chosen by ChooseDevice with the CLOUDGI_VK_DEVICE environment variable.
  // UNAVAILABLE when there is no Vulkan driver or no usable device.
  static absl::StatusOr<Context> Create();

  Context(Context&& other) noexcept;
  Context& operator=(Context&& other) noexcept;
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;
  ~Context();

  VkDevice device() const { return device_; }
  VkPhysicalDevice physical_device() const { return physical_; }
  const VkPhysicalDeviceProperties& properties() const { return properties_; }
  std::string device_name() const { return properties_.deviceName; }

  // A memory type index allowed by `type_bits` having all of `required`; `preferred` flags are
  // tried first (required | preferred), then `required` alone.
  absl::StatusOr<uint32_t> FindMemoryType(uint32_t type_bits, VkMemoryPropertyFlags required,
                                          VkMemoryPropertyFlags preferred = 0) const;

  // A CPU device (lavapipe) allocates device memory from the process heap. With
  // VK_EXT_external_memory_host, Buffer and Image memory of at least mapped_memory_min_bytes()
  // is instead pages mapped for it alone (resources.h) and unmapped when freed: a freed shadow
  // map, sun block or gather buffer goes back to the kernel at once, and leaves no hole in the
  // heap for other allocations to spread over (docs/tiles.md, "Device memory"). 0 (the default)
  // = never; tiled bakes set it. can_map_memory(): the device can (CPU devices only, where host
  // memory is all the memory there is).
  bool can_map_memory() const { return host_pointer_properties_ != nullptr; }
  VkDeviceSize mapped_memory_min_bytes() const { return mapped_min_bytes_; }
  void set_mapped_memory_min_bytes(VkDeviceSize bytes) { mapped_min_bytes_ = bytes; }
  // Whether memory of `bytes` for an image of `format` and `usage` (optimal tiling; format
  // VK_FORMAT_UNDEFINED: a buffer of `usage`) is to be mapped: over the minimum and importable
  // as the driver reports (asked once per kind).
  bool MapsMemory(VkDeviceSize bytes, VkFormat format, VkFlags usage) const;
  // The memory types a host allocation at `pointer` can be imported as (can_map_memory()).
  uint32_t HostMemoryTypes(void* pointer) const;

  // Records commands with `record` into a fresh primary command buffer, submits it and waits for
  // it to finish (a one-shot submission with a fence). `what` names the work in errors.
  absl::Status Submit(absl::string_view what,
                      const std::function<void(VkCommandBuffer)>& record) const;

  // The one T made for `key` in this context, made by `make()` (returning StatusOr<T>) on first
  // use and destroyed before the device. For compiled pipelines: lavapipe compiles each with
  // LLVM (~3 ms), and the octree build and the gather would otherwise compile theirs again for
  // every tile and bounce (~100 pipelines, 0.3 s, in an incremental bake). Not thread-safe,
  // like the command pool.
  template <typename T, typename Make>
  absl::StatusOr<const T*> Cached(const std::string& key, Make make) const {
    auto it = cache_.find(key);
    if (it == cache_.end()) {
      absl::StatusOr<T> made = make();
      if (!made.ok()) return made.status();
      it = cache_.emplace(key, std::make_shared<T>(*std::move(made))).first;
    }
    return static_cast<const T*>(it->second.get());
  }

 private:
  Context() = default;
  void Reset();

  VkInstance instance_ = VK_NULL_HANDLE;
  VkPhysicalDevice physical_ = VK_NULL_HANDLE;
  VkDevice device_ = VK_NULL_HANDLE;
  VkQueue queue_ = VK_NULL_HANDLE;
  uint32_t queue_family_ = 0;
  VkCommandPool command_pool_ = VK_NULL_HANDLE;
  VkPhysicalDeviceProperties properties_{};
  VkPhysicalDeviceMemoryProperties memory_{};
  mutable std::map<std::string, std::shared_ptr<void>> cache_;  // Cached(); cleared by Reset()
  PFN_vkGetMemoryHostPointerPropertiesEXT host_pointer_properties_ = nullptr;
  VkDeviceSize mapped_min_bytes_ = 0;
  mutable std::map<std::pair<VkFormat, VkFlags>, bool> importable_;  // MapsMemory()
};

}  // namespace cloudgi::gpu

#endif  // CLOUDGI_SERVER_GPU_CONTEXT_H_
