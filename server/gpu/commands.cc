#include "server/gpu/commands.h"

#include "common/status_macros.h"

namespace cloudgi::gpu {
namespace {

VkBufferImageCopy WholeImage(const Image& image) {
  VkBufferImageCopy copy{};
  copy.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
  copy.imageExtent = {image.width(), image.height(), 1};
  return copy;
}

// A global memory dependency between the given scopes.
void MemoryBarrier(VkCommandBuffer cmd, VkPipelineStageFlags2 src_stage, VkAccessFlags2 src_access,
                   VkPipelineStageFlags2 dst_stage, VkAccessFlags2 dst_access) {
  VkMemoryBarrier2 barrier{};
  barrier.sType = VK_STRUCTURE_TYPE_MEMORY_BARRIER_2;
  barrier.srcStageMask = src_stage;
  barrier.srcAccessMask = src_access;
  barrier.dstStageMask = dst_stage;
  barrier.dstAccessMask = dst_access;
  VkDependencyInfo dep{};
  dep.sType = VK_STRUCTURE_TYPE_DEPENDENCY_INFO;
  dep.memoryBarrierCount = 1;
  dep.pMemoryBarriers = &barrier;
  vkCmdPipelineBarrier2(cmd, &dep);
}

}  // namespace

void ImageBarrier(VkCommandBuffer cmd, const Image& image, VkImageLayout old_layout,
                  VkImageLayout new_layout, VkPipelineStageFlags2 src_stage,
                  VkAccessFlags2 src_access, VkPipelineStageFlags2 dst_stage,
                  VkAccessFlags2 dst_access) {
  VkImageMemoryBarrier2 barrier{};
  barrier.sType = VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER_2;
  barrier.srcStageMask = src_stage;
  barrier.srcAccessMask = src_access;
  barrier.dstStageMask = dst_stage;
  barrier.dstAccessMask = dst_access;
  barrier.oldLayout = old_layout;
  barrier.newLayout = new_layout;
  barrier.srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
  barrier.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
  barrier.image = image.handle();
  barrier.subresourceRange = {AspectOf(image.format()), 0, 1, 0, 1};
  VkDependencyInfo dep{};
  dep.sType = VK_STRUCTURE_TYPE_DEPENDENCY_INFO;
  dep.imageMemoryBarrierCount = 1;
  dep.pImageMemoryBarriers = &barrier;
  vkCmdPipelineBarrier2(cmd, &dep);
}

void DiscardToGeneral(VkCommandBuffer cmd, const Image& image) {
  ImageBarrier(cmd, image, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_GENERAL,
               VK_PIPELINE_STAGE_2_NONE, VK_ACCESS_2_NONE, VK_PIPELINE_STAGE_2_COMPUTE_SHADER_BIT,
               VK_ACCESS_2_SHADER_STORAGE_READ_BIT | VK_ACCESS_2_SHADER_STORAGE_WRITE_BIT);
}

void ComputeToComputeBarrier(VkCommandBuffer cmd) {
  MemoryBarrier(cmd, VK_PIPELINE_STAGE_2_COMPUTE_SHADER_BIT, VK_ACCESS_2_SHADER_WRITE_BIT,
                VK_PIPELINE_STAGE_2_COMPUTE_SHADER_BIT,
                VK_ACCESS_2_SHADER_READ_BIT | VK_ACCESS_2_SHADER_WRITE_BIT);
}

void ComputeToHostBarrier(VkCommandBuffer cmd) {
  MemoryBarrier(cmd, VK_PIPELINE_STAGE_2_COMPUTE_SHADER_BIT, VK_ACCESS_2_SHADER_WRITE_BIT,
                VK_PIPELINE_STAGE_2_HOST_BIT, VK_ACCESS_2_HOST_READ_BIT);
}

void RecordUpload(VkCommandBuffer cmd, const Buffer& staging, const Image& image,
                  VkImageLayout final_layout) {
  ImageBarrier(cmd, image, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL,
               VK_PIPELINE_STAGE_2_NONE, VK_ACCESS_2_NONE, VK_PIPELINE_STAGE_2_COPY_BIT,
               VK_ACCESS_2_TRANSFER_WRITE_BIT);
  const VkBufferImageCopy copy = WholeImage(image);
  vkCmdCopyBufferToImage(cmd, staging.handle(), image.handle(),
                         VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, &copy);
  const bool sampled = final_layout == VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL;
  ImageBarrier(
      cmd, image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, final_layout, VK_PIPELINE_STAGE_2_COPY_BIT,
      VK_ACCESS_2_TRANSFER_WRITE_BIT,
      sampled ? VK_PIPELINE_STAGE_2_FRAGMENT_SHADER_BIT | VK_PIPELINE_STAGE_2_COMPUTE_SHADER_BIT
              : VK_PIPELINE_STAGE_2_ALL_COMMANDS_BIT,
      sampled ? VK_ACCESS_2_SHADER_SAMPLED_READ_BIT : VK_ACCESS_2_MEMORY_READ_BIT);
}

absl::Status UploadImage(const Context& ctx, const Image& image, const void* data, size_t bytes,
                         VkImageLayout final_layout) {
  ASSIGN_OR_RETURN(Buffer staging, Buffer::Create(ctx, bytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT));
  staging.Upload(data, bytes);
  return ctx.Submit("image upload",
                    [&](VkCommandBuffer cmd) { RecordUpload(cmd, staging, image, final_layout); });
}

void RecordDownload(VkCommandBuffer cmd, const Image& image, VkImageLayout layout,
                    VkPipelineStageFlags2 src_stage, const Buffer& buffer, VkDeviceSize offset,
                    uint32_t first_row, uint32_t rows) {
  ImageBarrier(cmd, image, layout, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, src_stage,
               VK_ACCESS_2_MEMORY_WRITE_BIT, VK_PIPELINE_STAGE_2_COPY_BIT,
               VK_ACCESS_2_TRANSFER_READ_BIT);
  VkBufferImageCopy copy = WholeImage(image);
  copy.bufferOffset = offset;
  if (rows > 0) {
    copy.imageOffset.y = static_cast<int32_t>(first_row);
    copy.imageExtent.height = rows;
  }
  vkCmdCopyImageToBuffer(cmd, image.handle(), VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, buffer.handle(),
                         1, &copy);
  ImageBarrier(cmd, image, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, layout,
               VK_PIPELINE_STAGE_2_COPY_BIT, VK_ACCESS_2_TRANSFER_READ_BIT,
               VK_PIPELINE_STAGE_2_ALL_COMMANDS_BIT, VK_ACCESS_2_MEMORY_READ_BIT);
  MemoryBarrier(cmd, VK_PIPELINE_STAGE_2_COPY_BIT, VK_ACCESS_2_TRANSFER_WRITE_BIT,
                VK_PIPELINE_STAGE_2_HOST_BIT, VK_ACCESS_2_HOST_READ_BIT);
}

absl::Status DownloadImage(const Context& ctx, const Image& image, VkImageLayout layout,
                           VkPipelineStageFlags2 src_stage, void* out, size_t bytes) {
  ASSIGN_OR_RETURN(Buffer staging, Buffer::Create(ctx, bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT));
  RETURN_IF_ERROR(ctx.Submit("image readback", [&](VkCommandBuffer cmd) {
    RecordDownload(cmd, image, layout, src_stage, staging, 0);
  }));
  staging.Download(out, bytes);
  return absl::OkStatus();
}

}  // namespace cloudgi::gpu
