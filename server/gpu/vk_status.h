// VkResult -> absl::Status (design §3 status codes: out of memory is RESOURCE_EXHAUSTED).
#ifndef CLOUDGI_SERVER_GPU_VK_STATUS_H_
#define CLOUDGI_SERVER_GPU_VK_STATUS_H_

#include <vulkan/vulkan.h>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace cloudgi::gpu {

// OK for VK_SUCCESS; otherwise an error whose message names `what` and the VkResult.
absl::Status VkStatus(VkResult result, absl::string_view what);

}  // namespace cloudgi::gpu

#define RETURN_IF_VK_ERROR(expr, what) RETURN_IF_ERROR(::cloudgi::gpu::VkStatus((expr), (what)))

#endif  // CLOUDGI_SERVER_GPU_VK_STATUS_H_
