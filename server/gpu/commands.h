// Command-recording helpers (barriers) and one-shot image transfers through a staging buffer.
#ifndef CLOUDGI_SERVER_GPU_COMMANDS_H_
#define CLOUDGI_SERVER_GPU_COMMANDS_H_

#include <vulkan/vulkan.h>

#include <cstddef>

#include "absl/status/status.h"
#include "server/gpu/context.h"
#include "server/gpu/resources.h"

namespace cloudgi::gpu {

// A layout transition of the whole image (colour or depth aspect by its format), with the given
// synchronisation scopes (synchronization2 is core in 1.3, so stages and accesses are
// VkPipelineStageFlags2 values).
void ImageBarrier(VkCommandBuffer cmd, const Image& image, VkImageLayout old_layout,
                  VkImageLayout new_layout, VkPipelineStageFlags2 src_stage,
                  VkAccessFlags2 src_access, VkPipelineStageFlags2 dst_stage,
                  VkAccessFlags2 dst_access);

// UNDEFINED -> GENERAL (contents discarded) before compute-shader storage reads and writes.
void DiscardToGeneral(VkCommandBuffer cmd, const Image& image);

// Makes compute-shader writes visible to later compute-shader reads and writes.
void ComputeToComputeBarrier(VkCommandBuffer cmd);
// Makes compute-shader writes to host-visible memory visible to host reads after the submission.
void ComputeToHostBarrier(VkCommandBuffer cmd);

// Uploads tightly packed texels into `image` (whole image, any previous contents discarded)
// and leaves it in `final_layout`: SHADER_READ_ONLY_OPTIMAL for fragment shaders, or GENERAL
// for any later use.
absl::Status UploadImage(const Context& ctx, const Image& image, const void* data, size_t bytes,
                         VkImageLayout final_layout = VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL);

// Records the upload of `staging` (tightly packed texels) into the whole `image` (previous
// contents discarded), left in `final_layout` as UploadImage leaves it; `staging` must outlive
// the submission.
void RecordUpload(VkCommandBuffer cmd, const Buffer& staging, const Image& image,
                  VkImageLayout final_layout = VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL);

// Records a copy of the whole image (or of its `rows` rows from `first_row` on, when `rows` > 0),
// currently in `layout` after writes by `src_stage`, into `buffer` at `offset` as tightly packed
// texels, and makes it visible to host reads once the submission has completed; the image is
// left in `layout`.
void RecordDownload(VkCommandBuffer cmd, const Image& image, VkImageLayout layout,
                    VkPipelineStageFlags2 src_stage, const Buffer& buffer, VkDeviceSize offset,
                    uint32_t first_row = 0, uint32_t rows = 0);

// Copies the whole image, currently in `layout` after writes by `src_stage`, into `out` as
// tightly packed texels; the image is left in `layout`.
absl::Status DownloadImage(const Context& ctx, const Image& image, VkImageLayout layout,
                           VkPipelineStageFlags2 src_stage, void* out, size_t bytes);

}  // namespace cloudgi::gpu

#endif  // CLOUDGI_SERVER_GPU_COMMANDS_H_
