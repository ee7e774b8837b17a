#include "server/gpu/context.h"

#include <cstdlib>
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
  RETURN_IF_VK_ERROR(vkCreateDevice(ctx.physical_, &info, nullptr, &ctx.device_),
                     absl::StrCat("vkCreateDevice(", ctx.device_name(), ")"));
  vkGetDeviceQueue(ctx.device_, ctx.queue_family_, 0, &ctx.queue_);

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
