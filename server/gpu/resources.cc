#include "server/gpu/resources.h"

#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/check.h"
#include "common/status_macros.h"
#include "server/gpu/vk_status.h"

namespace cloudgi::gpu {

absl::StatusOr<DeviceMemory> DeviceMemory::Allocate(const Context& ctx,
                                                    const VkMemoryRequirements& req,
                                                    VkMemoryPropertyFlags required,
                                                    VkMemoryPropertyFlags preferred, bool mapped,
                                                    absl::string_view what) {
  DeviceMemory m;
  m.device_ = ctx.device();
  VkMemoryAllocateInfo alloc{};
  alloc.sType = VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO;
  alloc.allocationSize = req.size;
  uint32_t types = req.memoryTypeBits;
  VkImportMemoryHostPointerInfoEXT import{};
  if (mapped) {
    // Whole pages: mmap's alignment is a multiple of the import's (Context checks).
    const size_t page = static_cast<size_t>(sysconf(_SC_PAGESIZE));
    const size_t bytes = (static_cast<size_t>(req.size) + page - 1) / page * page;
    void* pages = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (pages == MAP_FAILED) {
      return absl::ResourceExhaustedError(
          absl::StrCat("mmap of ", bytes, " bytes for a ", what, ": ", std::strerror(errno)));
    }
    m.pages_ = pages;
    m.page_bytes_ = bytes;
    const uint32_t importable = types & ctx.HostMemoryTypes(pages);
    if (importable != 0) {
      types = importable;
      import.sType = VK_STRUCTURE_TYPE_IMPORT_MEMORY_HOST_POINTER_INFO_EXT;
      import.handleType = VK_EXTERNAL_MEMORY_HANDLE_TYPE_HOST_ALLOCATION_BIT_EXT;
      import.pHostPointer = pages;
      alloc.pNext = &import;
      alloc.allocationSize = bytes;
    } else {  // no type of the resource's takes these pages: the driver's own memory, as before
      munmap(pages, bytes);
      m.pages_ = nullptr;
      m.page_bytes_ = 0;
      mapped = false;
    }
  }
  ASSIGN_OR_RETURN(alloc.memoryTypeIndex, ctx.FindMemoryType(types, required, preferred));
  RETURN_IF_VK_ERROR(vkAllocateMemory(m.device_, &alloc, nullptr, &m.memory_),
                     absl::StrCat("vkAllocateMemory (", what, mapped ? ", imported" : "", ")"));
  return m;
}

DeviceMemory& DeviceMemory::operator=(DeviceMemory&& other) noexcept {
  if (this == &other) return *this;
  Reset();
  device_ = std::exchange(other.device_, VK_NULL_HANDLE);
  memory_ = std::exchange(other.memory_, VK_NULL_HANDLE);
  pages_ = std::exchange(other.pages_, nullptr);
  page_bytes_ = std::exchange(other.page_bytes_, 0);
  return *this;
}

void DeviceMemory::Reset() {
  if (memory_ != VK_NULL_HANDLE) vkFreeMemory(device_, memory_, nullptr);
  if (pages_ != nullptr) munmap(pages_, page_bytes_);  // after the memory that imported them
  device_ = VK_NULL_HANDLE;
  memory_ = VK_NULL_HANDLE;
  pages_ = nullptr;
  page_bytes_ = 0;
}

absl::StatusOr<Buffer> Buffer::Create(const Context& ctx, VkDeviceSize size,
                                      VkBufferUsageFlags usage) {
  if (size == 0) return absl::InvalidArgumentError("a Vulkan buffer needs a size > 0");
  Buffer b;
  b.device_ = ctx.device();
  b.size_ = size;
  const bool mapped = ctx.MapsMemory(size, VK_FORMAT_UNDEFINED, usage);
  VkExternalMemoryBufferCreateInfo external{};
  external.sType = VK_STRUCTURE_TYPE_EXTERNAL_MEMORY_BUFFER_CREATE_INFO;
  external.handleTypes = VK_EXTERNAL_MEMORY_HANDLE_TYPE_HOST_ALLOCATION_BIT_EXT;
  VkBufferCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO;
  info.pNext = mapped ? &external : nullptr;
  info.size = size;
  info.usage = usage;
  info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  const std::string what = absl::StrCat("buffer of ", size, " bytes");
  RETURN_IF_VK_ERROR(vkCreateBuffer(b.device_, &info, nullptr, &b.buffer_),
                     absl::StrCat("vkCreateBuffer (", what, ")"));
  VkMemoryRequirements req;
  vkGetBufferMemoryRequirements(b.device_, b.buffer_, &req);
  ASSIGN_OR_RETURN(b.memory_, DeviceMemory::Allocate(ctx, req,
                                                     VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT |
                                                         VK_MEMORY_PROPERTY_HOST_COHERENT_BIT,
                                                     0, mapped, what));
  RETURN_IF_VK_ERROR(vkBindBufferMemory(b.device_, b.buffer_, b.memory_.handle(), 0),
                     "vkBindBufferMemory");
  RETURN_IF_VK_ERROR(vkMapMemory(b.device_, b.memory_.handle(), 0, VK_WHOLE_SIZE, 0, &b.mapped_),
                     absl::StrCat("vkMapMemory (", what, ")"));
  return b;
}

Buffer& Buffer::operator=(Buffer&& other) noexcept {
  if (this == &other) return *this;
  Reset();
  device_ = std::exchange(other.device_, VK_NULL_HANDLE);
  buffer_ = std::exchange(other.buffer_, VK_NULL_HANDLE);
  memory_ = std::move(other.memory_);
  size_ = std::exchange(other.size_, 0);
  mapped_ = std::exchange(other.mapped_, nullptr);
  return *this;
}

void Buffer::Reset() {
  if (device_ == VK_NULL_HANDLE) return;
  if (buffer_ != VK_NULL_HANDLE) vkDestroyBuffer(device_, buffer_, nullptr);
  memory_ = DeviceMemory();  // vkFreeMemory unmaps vkMapMemory's mapping too
  device_ = VK_NULL_HANDLE;
  buffer_ = VK_NULL_HANDLE;
  mapped_ = nullptr;
}

void Buffer::Upload(const void* data, VkDeviceSize bytes, VkDeviceSize offset) {
  if (bytes == 0) return;
  CHECK(mapped_ != nullptr && offset + bytes <= size_);
  std::memcpy(static_cast<char*>(mapped_) + offset, data, bytes);
}

void Buffer::Download(void* data, VkDeviceSize bytes, VkDeviceSize offset) const {
  if (bytes == 0) return;
  CHECK(mapped_ != nullptr && offset + bytes <= size_);
  std::memcpy(data, static_cast<const char*>(mapped_) + offset, bytes);
}

bool IsDepthFormat(VkFormat format) {
  return format == VK_FORMAT_D32_SFLOAT || format == VK_FORMAT_D16_UNORM ||
         format == VK_FORMAT_D24_UNORM_S8_UINT || format == VK_FORMAT_D32_SFLOAT_S8_UINT;
}

VkImageAspectFlags AspectOf(VkFormat format) {
  return IsDepthFormat(format) ? VK_IMAGE_ASPECT_DEPTH_BIT : VK_IMAGE_ASPECT_COLOR_BIT;
}

absl::StatusOr<Image> Image::Create(const Context& ctx, uint32_t width, uint32_t height,
                                    VkFormat format, VkImageUsageFlags usage) {
  if (width == 0 || height == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("a Vulkan image needs a size > 0, got ", width, "x", height));
  }
  Image img;
  img.device_ = ctx.device();
  img.format_ = format;
  img.width_ = width;
  img.height_ = height;
  const std::string what = absl::StrCat(width, "x", height, " image (format ", format, ")");
  VkExternalMemoryImageCreateInfo external{};
  external.sType = VK_STRUCTURE_TYPE_EXTERNAL_MEMORY_IMAGE_CREATE_INFO;
  external.handleTypes = VK_EXTERNAL_MEMORY_HANDLE_TYPE_HOST_ALLOCATION_BIT_EXT;
  VkImageCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO;
  info.imageType = VK_IMAGE_TYPE_2D;
  info.format = format;
  info.extent = {width, height, 1};
  info.mipLevels = 1;
  info.arrayLayers = 1;
  info.samples = VK_SAMPLE_COUNT_1_BIT;
  info.tiling = VK_IMAGE_TILING_OPTIMAL;
  info.usage = usage;
  info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  info.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
  RETURN_IF_VK_ERROR(vkCreateImage(img.device_, &info, nullptr, &img.image_),
                     absl::StrCat("vkCreateImage (", what, ")"));
  VkMemoryRequirements req;
  vkGetImageMemoryRequirements(img.device_, img.image_, &req);
  // Its size is known once it exists: one to be mapped is made again, importable.
  const bool mapped = ctx.MapsMemory(req.size, format, usage);
  if (mapped) {
    vkDestroyImage(img.device_, img.image_, nullptr);
    img.image_ = VK_NULL_HANDLE;
    info.pNext = &external;
    RETURN_IF_VK_ERROR(vkCreateImage(img.device_, &info, nullptr, &img.image_),
                       absl::StrCat("vkCreateImage (", what, ", importable)"));
    vkGetImageMemoryRequirements(img.device_, img.image_, &req);
  }
  ASSIGN_OR_RETURN(
      img.memory_,
      DeviceMemory::Allocate(ctx, req, 0, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, mapped, what));
  RETURN_IF_VK_ERROR(vkBindImageMemory(img.device_, img.image_, img.memory_.handle(), 0),
                     "vkBindImageMemory");
  VkImageViewCreateInfo view{};
  view.sType = VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO;
  view.image = img.image_;
  view.viewType = VK_IMAGE_VIEW_TYPE_2D;
  view.format = format;
  view.subresourceRange = {AspectOf(format), 0, 1, 0, 1};
  RETURN_IF_VK_ERROR(vkCreateImageView(img.device_, &view, nullptr, &img.view_),
                     absl::StrCat("vkCreateImageView (", what, ")"));
  return img;
}

Image& Image::operator=(Image&& other) noexcept {
  if (this == &other) return *this;
  Reset();
  device_ = std::exchange(other.device_, VK_NULL_HANDLE);
  image_ = std::exchange(other.image_, VK_NULL_HANDLE);
  view_ = std::exchange(other.view_, VK_NULL_HANDLE);
  memory_ = std::move(other.memory_);
  format_ = other.format_;
  width_ = other.width_;
  height_ = other.height_;
  return *this;
}

void Image::Reset() {
  if (device_ == VK_NULL_HANDLE) return;
  if (view_ != VK_NULL_HANDLE) vkDestroyImageView(device_, view_, nullptr);
  if (image_ != VK_NULL_HANDLE) vkDestroyImage(device_, image_, nullptr);
  memory_ = DeviceMemory();
  device_ = VK_NULL_HANDLE;
  view_ = VK_NULL_HANDLE;
  image_ = VK_NULL_HANDLE;
}

absl::StatusOr<Sampler> Sampler::Create(const Context& ctx, VkFilter filter,
                                        VkSamplerAddressMode address_mode) {
  Sampler s;
  s.device_ = ctx.device();
  VkSamplerCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_SAMPLER_CREATE_INFO;
  info.magFilter = filter;
  info.minFilter = filter;
  info.mipmapMode = VK_SAMPLER_MIPMAP_MODE_NEAREST;
  info.addressModeU = address_mode;
  info.addressModeV = address_mode;
  info.addressModeW = address_mode;
  info.maxLod = 0.0f;
  RETURN_IF_VK_ERROR(vkCreateSampler(s.device_, &info, nullptr, &s.sampler_), "vkCreateSampler");
  return s;
}

Sampler& Sampler::operator=(Sampler&& other) noexcept {
  if (this == &other) return *this;
  Reset();
  device_ = std::exchange(other.device_, VK_NULL_HANDLE);
  sampler_ = std::exchange(other.sampler_, VK_NULL_HANDLE);
  return *this;
}

void Sampler::Reset() {
  if (device_ != VK_NULL_HANDLE && sampler_ != VK_NULL_HANDLE) {
    vkDestroySampler(device_, sampler_, nullptr);
  }
  device_ = VK_NULL_HANDLE;
  sampler_ = VK_NULL_HANDLE;
}

}  // namespace cloudgi::gpu
