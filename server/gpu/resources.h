// Memory-backed Vulkan resources: buffers, 2D images (with a view) and samplers. Move-only;
// created by Create(), freed by the destructor; they borrow the Context's device.
#ifndef CLOUDGI_SERVER_GPU_RESOURCES_H_
#define CLOUDGI_SERVER_GPU_RESOURCES_H_

#include <vulkan/vulkan.h>

#include <cstddef>
#include <cstdint>
#include <utility>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "server/gpu/context.h"

namespace cloudgi::gpu {

// A VkDeviceMemory and, where it is imported host memory (Context::MapsMemory), the pages
// mapped for it, unmapped after the memory is freed. What Buffer and Image hold.
class DeviceMemory {
 public:
  // Memory for `req` of a type with `required` flags (`preferred` tried first). `mapped`: pages
  // mapped for it alone and imported (the resource was created importable; Context::MapsMemory),
  // or the driver's memory where none of the resource's memory types takes them. `what` names
  // the resource in errors.
  static absl::StatusOr<DeviceMemory> Allocate(const Context& ctx, const VkMemoryRequirements& req,
                                               VkMemoryPropertyFlags required,
                                               VkMemoryPropertyFlags preferred, bool mapped,
                                               absl::string_view what);
  DeviceMemory() = default;
  DeviceMemory(DeviceMemory&& other) noexcept { *this = std::move(other); }
  DeviceMemory& operator=(DeviceMemory&& other) noexcept;
  DeviceMemory(const DeviceMemory&) = delete;
  DeviceMemory& operator=(const DeviceMemory&) = delete;
  ~DeviceMemory() { Reset(); }

  VkDeviceMemory handle() const { return memory_; }
  bool mapped() const { return pages_ != nullptr; }  // pages of its own, not the driver's heap

 private:
  void Reset();
  VkDevice device_ = VK_NULL_HANDLE;
  VkDeviceMemory memory_ = VK_NULL_HANDLE;
  void* pages_ = nullptr;
  size_t page_bytes_ = 0;
};

// A host-visible, host-coherent buffer, persistently mapped (fine for lavapipe and for the
// small per-model data of the foundation; staging to device-local memory can come later).
class Buffer {
 public:
  static absl::StatusOr<Buffer> Create(const Context& ctx, VkDeviceSize size,
                                       VkBufferUsageFlags usage);
  Buffer() = default;
  Buffer(Buffer&& other) noexcept { *this = std::move(other); }
  Buffer& operator=(Buffer&& other) noexcept;
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  ~Buffer() { Reset(); }

  VkBuffer handle() const { return buffer_; }
  VkDeviceSize size() const { return size_; }
  // Copies bytes in / out of the mapping; ranges past the end are programmer bugs (CHECK).
  void Upload(const void* data, VkDeviceSize bytes, VkDeviceSize offset = 0);
  void Download(void* data, VkDeviceSize bytes, VkDeviceSize offset = 0) const;
  bool memory_mapped() const { return memory_.mapped(); }  // DeviceMemory::mapped()
  // The mapping itself (size() bytes), to fill in place rather than copy from a host array.
  void* mapped() { return mapped_; }

 private:
  void Reset();
  VkDevice device_ = VK_NULL_HANDLE;
  VkBuffer buffer_ = VK_NULL_HANDLE;
  DeviceMemory memory_;
  VkDeviceSize size_ = 0;
  void* mapped_ = nullptr;
};

// True for the depth formats used here (D32_SFLOAT, D16_UNORM, D24/D32 with stencil).
bool IsDepthFormat(VkFormat format);
// The aspect of a whole-image view or barrier: DEPTH for depth formats, else COLOR.
VkImageAspectFlags AspectOf(VkFormat format);

// A single-mip, single-layer 2D image in device-local memory (where the device has it) with a
// colour (or, for a depth format, depth) view. Starts in VK_IMAGE_LAYOUT_UNDEFINED.
class Image {
 public:
  static absl::StatusOr<Image> Create(const Context& ctx, uint32_t width, uint32_t height,
                                      VkFormat format, VkImageUsageFlags usage);
  Image() = default;
  Image(Image&& other) noexcept { *this = std::move(other); }
  Image& operator=(Image&& other) noexcept;
  Image(const Image&) = delete;
  Image& operator=(const Image&) = delete;
  ~Image() { Reset(); }

  VkImage handle() const { return image_; }
  VkImageView view() const { return view_; }
  VkFormat format() const { return format_; }
  uint32_t width() const { return width_; }
  uint32_t height() const { return height_; }
  bool memory_mapped() const { return memory_.mapped(); }  // DeviceMemory::mapped()

 private:
  void Reset();
  VkDevice device_ = VK_NULL_HANDLE;
  VkImage image_ = VK_NULL_HANDLE;
  VkImageView view_ = VK_NULL_HANDLE;
  DeviceMemory memory_;
  VkFormat format_ = VK_FORMAT_UNDEFINED;
  uint32_t width_ = 0;
  uint32_t height_ = 0;
};

class Sampler {
 public:
  static absl::StatusOr<Sampler> Create(const Context& ctx, VkFilter filter,
                                        VkSamplerAddressMode address_mode);
  Sampler() = default;
  Sampler(Sampler&& other) noexcept { *this = std::move(other); }
  Sampler& operator=(Sampler&& other) noexcept;
  Sampler(const Sampler&) = delete;
  Sampler& operator=(const Sampler&) = delete;
  ~Sampler() { Reset(); }

  VkSampler handle() const { return sampler_; }

 private:
  void Reset();
  VkDevice device_ = VK_NULL_HANDLE;
  VkSampler sampler_ = VK_NULL_HANDLE;
};

}  // namespace cloudgi::gpu

#endif  // CLOUDGI_SERVER_GPU_RESOURCES_H_
