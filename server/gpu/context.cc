#include "server/gpu/context.h"

#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "server/gpu/vk_status.h"

namespace cloudgi::gpu {
namespace {

int TypeRank(VkPhysicalDeviceType type) {
  switch (type) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU:
      return 0;
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU:
      return 1;
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU:
      return 2;
    case VK_PHYSICAL_DEVICE_TYPE_CPU:
      return 3;
    default:
      return 4;
  }
}

// The queue family with graphics and compute, or -1.
int FindQueueFamily(VkPhysicalDevice physical) {
  uint32_t count = 0;
  vkGetPhysicalDeviceQueueFamilyProperties(physical, &count, nullptr);
  std::vector<VkQueueFamilyProperties> families(count);
  vkGetPhysicalDeviceQueueFamilyProperties(physical, &count, families.data());
  const VkQueueFlags want = VK_QUEUE_GRAPHICS_BIT | VK_QUEUE_COMPUTE_BIT;
  for (uint32_t i = 0; i < count; ++i) {
    if ((families[i].queueFlags & want) == want) return static_cast<int>(i);
  }
  return -1;
}

DeviceCandidate Describe(VkPhysicalDevice physical) {
  VkPhysicalDeviceProperties props;
  vkGetPhysicalDeviceProperties(physical, &props);
  VkPhysicalDeviceVulkan13Features f13{};
  f13.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_3_FEATURES;
  VkPhysicalDeviceFeatures2 features{};
  features.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2;
  features.pNext = &f13;
  const bool is13 = props.apiVersion >= VK_API_VERSION_1_3;
  if (is13) vkGetPhysicalDeviceFeatures2(physical, &features);
  return {props.deviceName, props.deviceType,
          is13 && f13.dynamicRendering == VK_TRUE && f13.synchronization2 == VK_TRUE &&
              FindQueueFamily(physical) >= 0};
}

constexpr const char* kHostMemoryExtension = VK_EXT_EXTERNAL_MEMORY_HOST_EXTENSION_NAME;

// Whether a CPU device can import host allocations as its memory, at page alignment (what mmap
// gives). Only CPU devices: a GPU reads imported host memory over the bus.
bool CanImportPages(VkPhysicalDevice physical, const VkPhysicalDeviceProperties& props) {
  if (props.deviceType != VK_PHYSICAL_DEVICE_TYPE_CPU) return false;
  uint32_t count = 0;
  vkEnumerateDeviceExtensionProperties(physical, nullptr, &count, nullptr);
  std::vector<VkExtensionProperties> extensions(count);
  vkEnumerateDeviceExtensionProperties(physical, nullptr, &count, extensions.data());
  bool found = false;
  for (const VkExtensionProperties& e : extensions) {
    found = found || std::strcmp(e.extensionName, kHostMemoryExtension) == 0;
  }
  if (!found) return false;
  VkPhysicalDeviceExternalMemoryHostPropertiesEXT host{};
  host.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_EXTERNAL_MEMORY_HOST_PROPERTIES_EXT;
  VkPhysicalDeviceProperties2 props2{};
  props2.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2;
  props2.pNext = &host;
  vkGetPhysicalDeviceProperties2(physical, &props2);
  const long page = sysconf(_SC_PAGESIZE);
  return page > 0 && host.minImportedHostPointerAlignment > 0 &&
         static_cast<VkDeviceSize>(page) % host.minImportedHostPointerAlignment == 0;
}

absl::StatusOr<VkInstance> CreateInstance() {
  uint32_t version = 0;
  if (vkEnumerateInstanceVersion(&version) != VK_SUCCESS || version < VK_API_VERSION_1_3) {
    return absl::UnavailableError("Vulkan 1.3 loader not available");
  }
  VkApplicationInfo app{};
  app.sType = VK_STRUCTURE_TYPE_APPLICATION_INFO;
  app.pApplicationName = "cloudgi";
  app.pEngineName = "cloudgi";
  app.apiVersion = VK_API_VERSION_1_3;
  VkInstanceCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO;
  info.pApplicationInfo = &app;
  VkInstance instance = VK_NULL_HANDLE;
  const VkResult r = vkCreateInstance(&info, nullptr, &instance);
  if (r != VK_SUCCESS) {
    return absl::UnavailableError(
        absl::StrCat("no Vulkan driver: vkCreateInstance failed (", static_cast<int>(r), ")"));
  }
  return instance;
}

}  // namespace

absl::StatusOr<int> ChooseDevice(const std::vector<DeviceCandidate>& devices,
                                 absl::string_view override_spec) {
  const std::string spec(absl::StripAsciiWhitespace(override_spec));
  if (!spec.empty()) {
    int index = -1;
    int parsed = 0;  // SimpleAtoi writes 0 on failure, so parse into a separate variable
    if (absl::SimpleAtoi(spec, &parsed)) {
      index = parsed;
      if (index < 0 || index >= static_cast<int>(devices.size())) {
        return absl::UnavailableError(
            absl::StrCat("CLOUDGI_VK_DEVICE=", spec, ": only ", devices.size(), " Vulkan devices"));
      }
    } else {
      for (size_t i = 0; i < devices.size() && index < 0; ++i) {
        if (absl::StrContains(absl::AsciiStrToLower(devices[i].name), absl::AsciiStrToLower(spec)))
          index = static_cast<int>(i);
      }
      if (index < 0) {
        return absl::UnavailableError(
            absl::StrCat("CLOUDGI_VK_DEVICE=", spec, ": no Vulkan device name contains it"));
      }
    }
    if (!devices[index].usable) {
      return absl::UnavailableError(absl::StrCat(
          "CLOUDGI_VK_DEVICE=", spec, ": device '", devices[index].name,
          "' lacks Vulkan 1.3 dynamic rendering/synchronization2 or a graphics+compute queue"));
    }
    return index;
  }
  int best = -1;
  for (size_t i = 0; i < devices.size(); ++i) {
    if (!devices[i].usable) continue;
    if (best < 0 || TypeRank(devices[i].type) < TypeRank(devices[best].type)) {
      best = static_cast<int>(i);
    }
  }
  if (best < 0) {
    return absl::UnavailableError(
        absl::StrCat("no usable Vulkan 1.3 device among ", devices.size(), " devices"));
  }
  return best;
}

absl::StatusOr<Context> Context::Create() {
  Context ctx;
  ASSIGN_OR_RETURN(ctx.instance_, CreateInstance());
  uint32_t count = 0;
  vkEnumeratePhysicalDevices(ctx.instance_, &count, nullptr);
  std::vector<VkPhysicalDevice> physicals(count);
  vkEnumeratePhysicalDevices(ctx.instance_, &count, physicals.data());
  std::vector<DeviceCandidate> candidates;
  for (VkPhysicalDevice p : physicals) candidates.push_back(Describe(p));
  const char* env = std::getenv("CLOUDGI_VK_DEVICE");
  ASSIGN_OR_RETURN(const int chosen, ChooseDevice(candidates, env ? env : ""));
  ctx.physical_ = physicals[chosen];
  ctx.queue_family_ = static_cast<uint32_t>(FindQueueFamily(ctx.physical_));
  vkGetPhysicalDeviceProperties(ctx.physical_, &ctx.properties_);
  vkGetPhysicalDeviceMemoryProperties(ctx.physical_, &ctx.memory_);

  const float priority = 1.0f;
  VkDeviceQueueCreateInfo queue{};
  queue.sType = VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO;
  queue.queueFamilyIndex = ctx.queue_family_;
  queue.queueCount = 1;
  queue.pQueuePriorities = &priority;
  VkPhysicalDeviceVulkan13Features f13{};
  f13.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_3_FEATURES;
  f13.dynamicRendering = VK_TRUE;
  f13.synchronization2 = VK_TRUE;
  VkDeviceCreateInfo info{};
  info.sType = VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO;
  info.pNext = &f13;
  info.queueCreateInfoCount = 1;
  info.pQueueCreateInfos = &queue;
  const bool import = CanImportPages(ctx.physical_, ctx.properties_);
  if (import) {
    info.enabledExtensionCount = 1;
    info.ppEnabledExtensionNames = &kHostMemoryExtension;
  }
  RETURN_IF_VK_ERROR(vkCreateDevice(ctx.physical_, &info, nullptr, &ctx.device_),
                     absl::StrCat("vkCreateDevice(", ctx.device_name(), ")"));
  vkGetDeviceQueue(ctx.device_, ctx.queue_family_, 0, &ctx.queue_);
  if (import) {
    ctx.host_pointer_properties_ = reinterpret_cast<PFN_vkGetMemoryHostPointerPropertiesEXT>(
        vkGetDeviceProcAddr(ctx.device_, "vkGetMemoryHostPointerPropertiesEXT"));
  }

  VkCommandPoolCreateInfo pool{};
  pool.sType = VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO;
  pool.flags = VK_COMMAND_POOL_CREATE_TRANSIENT_BIT;
  pool.queueFamilyIndex = ctx.queue_family_;
  RETURN_IF_VK_ERROR(vkCreateCommandPool(ctx.device_, &pool, nullptr, &ctx.command_pool_),
                     "vkCreateCommandPool");
  return ctx;
}

Context::Context(Context&& other) noexcept { *this = std::move(other); }

Context& Context::operator=(Context&& other) noexcept {
  if (this == &other) return *this;
  Reset();
  instance_ = std::exchange(other.instance_, VK_NULL_HANDLE);
  physical_ = std::exchange(other.physical_, VK_NULL_HANDLE);
  device_ = std::exchange(other.device_, VK_NULL_HANDLE);
  queue_ = std::exchange(other.queue_, VK_NULL_HANDLE);
  queue_family_ = other.queue_family_;
  command_pool_ = std::exchange(other.command_pool_, VK_NULL_HANDLE);
  properties_ = other.properties_;
  memory_ = other.memory_;
  cache_ = std::move(other.cache_);
  host_pointer_properties_ = std::exchange(other.host_pointer_properties_, nullptr);
  mapped_min_bytes_ = other.mapped_min_bytes_;
  importable_ = std::move(other.importable_);
  return *this;
}

Context::~Context() { Reset(); }

void Context::Reset() {
  if (device_ != VK_NULL_HANDLE) {
    vkDeviceWaitIdle(device_);
    cache_.clear();  // its objects borrow the device
    if (command_pool_ != VK_NULL_HANDLE) vkDestroyCommandPool(device_, command_pool_, nullptr);
    vkDestroyDevice(device_, nullptr);
  }
  if (instance_ != VK_NULL_HANDLE) vkDestroyInstance(instance_, nullptr);
  instance_ = VK_NULL_HANDLE;
  device_ = VK_NULL_HANDLE;
  command_pool_ = VK_NULL_HANDLE;
}

absl::StatusOr<uint32_t> Context::FindMemoryType(uint32_t type_bits, VkMemoryPropertyFlags required,
                                                 VkMemoryPropertyFlags preferred) const {
  for (const VkMemoryPropertyFlags want : {required | preferred, required}) {
    for (uint32_t i = 0; i < memory_.memoryTypeCount; ++i) {
      if ((type_bits & (1u << i)) && (memory_.memoryTypes[i].propertyFlags & want) == want) {
        return i;
      }
    }
  }
  return absl::ResourceExhaustedError(
      absl::StrCat("no Vulkan memory type with flags ", required, " on ", device_name()));
}

bool Context::MapsMemory(VkDeviceSize bytes, VkFormat format, VkFlags usage) const {
  if (!can_map_memory() || mapped_min_bytes_ == 0 || bytes < mapped_min_bytes_) return false;
  auto [it, fresh] = importable_.try_emplace({format, usage}, false);
  if (!fresh) return it->second;
  constexpr VkExternalMemoryHandleTypeFlagBits kHost =
      VK_EXTERNAL_MEMORY_HANDLE_TYPE_HOST_ALLOCATION_BIT_EXT;
  VkExternalMemoryProperties props{};
  if (format == VK_FORMAT_UNDEFINED) {
    VkPhysicalDeviceExternalBufferInfo info{};
    info.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_EXTERNAL_BUFFER_INFO;
    info.usage = usage;
    info.handleType = kHost;
    VkExternalBufferProperties out{};
    out.sType = VK_STRUCTURE_TYPE_EXTERNAL_BUFFER_PROPERTIES;
    vkGetPhysicalDeviceExternalBufferProperties(physical_, &info, &out);
    props = out.externalMemoryProperties;
  } else {
    VkPhysicalDeviceExternalImageFormatInfo external{};
    external.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_EXTERNAL_IMAGE_FORMAT_INFO;
    external.handleType = kHost;
    VkPhysicalDeviceImageFormatInfo2 info{};
    info.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_IMAGE_FORMAT_INFO_2;
    info.pNext = &external;
    info.format = format;
    info.type = VK_IMAGE_TYPE_2D;
    info.tiling = VK_IMAGE_TILING_OPTIMAL;
    info.usage = usage;
    VkExternalImageFormatProperties out_external{};
    out_external.sType = VK_STRUCTURE_TYPE_EXTERNAL_IMAGE_FORMAT_PROPERTIES;
    VkImageFormatProperties2 out{};
    out.sType = VK_STRUCTURE_TYPE_IMAGE_FORMAT_PROPERTIES_2;
    out.pNext = &out_external;
    if (vkGetPhysicalDeviceImageFormatProperties2(physical_, &info, &out) != VK_SUCCESS) {
      return false;
    }
    props = out_external.externalMemoryProperties;
  }
  it->second = (props.externalMemoryFeatures & VK_EXTERNAL_MEMORY_FEATURE_IMPORTABLE_BIT) != 0 &&
               (props.compatibleHandleTypes & kHost) != 0;
  return it->second;
}

uint32_t Context::HostMemoryTypes(void* pointer) const {
  if (!can_map_memory()) return 0;
  VkMemoryHostPointerPropertiesEXT props{};
  props.sType = VK_STRUCTURE_TYPE_MEMORY_HOST_POINTER_PROPERTIES_EXT;
  if (host_pointer_properties_(device_, VK_EXTERNAL_MEMORY_HANDLE_TYPE_HOST_ALLOCATION_BIT_EXT,
                               pointer, &props) != VK_SUCCESS) {
    return 0;
  }
  return props.memoryTypeBits;
}

absl::Status Context::Submit(absl::string_view what,
                             const std::function<void(VkCommandBuffer)>& record) const {
  VkCommandBufferAllocateInfo alloc{};
  alloc.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO;
  alloc.commandPool = command_pool_;
  alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  alloc.commandBufferCount = 1;
  VkCommandBuffer cmd = VK_NULL_HANDLE;
  RETURN_IF_VK_ERROR(vkAllocateCommandBuffers(device_, &alloc, &cmd),
                     absl::StrCat(what, ": vkAllocateCommandBuffers"));
  VkFence fence = VK_NULL_HANDLE;
  VkFenceCreateInfo fence_info{};
  fence_info.sType = VK_STRUCTURE_TYPE_FENCE_CREATE_INFO;
  absl::Status status = VkStatus(vkCreateFence(device_, &fence_info, nullptr, &fence),
                                 absl::StrCat(what, ": vkCreateFence"));
  if (status.ok()) {
    VkCommandBufferBeginInfo begin{};
    begin.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
    begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    vkBeginCommandBuffer(cmd, &begin);
    record(cmd);
    status = VkStatus(vkEndCommandBuffer(cmd), absl::StrCat(what, ": vkEndCommandBuffer"));
  }
  if (status.ok()) {
    VkSubmitInfo submit{};
    submit.sType = VK_STRUCTURE_TYPE_SUBMIT_INFO;
    submit.commandBufferCount = 1;
    submit.pCommandBuffers = &cmd;
    status =
        VkStatus(vkQueueSubmit(queue_, 1, &submit, fence), absl::StrCat(what, ": vkQueueSubmit"));
  }
  if (status.ok()) {
    status = VkStatus(vkWaitForFences(device_, 1, &fence, VK_TRUE, UINT64_MAX),
                      absl::StrCat(what, ": vkWaitForFences"));
  }
  if (fence != VK_NULL_HANDLE) vkDestroyFence(device_, fence, nullptr);
  vkFreeCommandBuffers(device_, command_pool_, 1, &cmd);
  return status;
}

}  // namespace cloudgi::gpu
