// Device memory mapped for itself on a CPU device (gpu::Context::MapsMemory): which resources
// get pages of their own, and that the device reads and writes them as it does its own memory.
#include <gtest/gtest.h>

#include <cstdint>
#include <optional>
#include <vector>

#include "server/gpu/commands.h"
#include "server/gpu/context.h"
#include "server/gpu/resources.h"

namespace cloudgi::gpu {
namespace {

constexpr VkDeviceSize kMiB = VkDeviceSize{1} << 20;
constexpr VkImageUsageFlags kCopyUsage = VK_IMAGE_USAGE_TRANSFER_SRC_BIT |
                                         VK_IMAGE_USAGE_TRANSFER_DST_BIT |
                                         VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT;

class DeviceMemoryTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<Context> ctx = Context::Create();
    ASSERT_TRUE(ctx.ok()) << ctx.status();
    ctx_.emplace(*std::move(ctx));
    if (!ctx_->can_map_memory()) {
      GTEST_SKIP() << ctx_->device_name() << " imports no host memory (not a CPU device)";
    }
  }
  std::optional<Context> ctx_;
};

TEST_F(DeviceMemoryTest, OnlyResourcesOverTheMinimumAreMapped) {
  Context& ctx = *ctx_;
  EXPECT_EQ(ctx.mapped_memory_min_bytes(), 0u);  // off unless a bake asks
  absl::StatusOr<Buffer> off = Buffer::Create(ctx, 4 * kMiB, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
  ASSERT_TRUE(off.ok()) << off.status();
  EXPECT_FALSE(off->memory_mapped());

  ctx.set_mapped_memory_min_bytes(kMiB);
  absl::StatusOr<Buffer> small = Buffer::Create(ctx, kMiB - 1, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
  absl::StatusOr<Buffer> large = Buffer::Create(ctx, kMiB, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
  ASSERT_TRUE(small.ok() && large.ok());
  EXPECT_FALSE(small->memory_mapped());
  EXPECT_TRUE(large->memory_mapped());
  // 512 x 256 x 4 B = 512 KiB; 1024 x 512 x 4 B = 2 MiB.
  absl::StatusOr<Image> little = Image::Create(ctx, 512, 256, VK_FORMAT_R32_SFLOAT, kCopyUsage);
  absl::StatusOr<Image> big = Image::Create(ctx, 1024, 512, VK_FORMAT_R32_SFLOAT, kCopyUsage);
  absl::StatusOr<Image> depth = Image::Create(ctx, 1024, 512, VK_FORMAT_D32_SFLOAT,
                                              VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT);
  ASSERT_TRUE(little.ok() && big.ok() && depth.ok());
  EXPECT_FALSE(little->memory_mapped());
  EXPECT_TRUE(big->memory_mapped());
  EXPECT_TRUE(depth->memory_mapped());

  // Moved resources keep their pages; a moved-from one holds none.
  Buffer moved = *std::move(large);
  EXPECT_TRUE(moved.memory_mapped());
  EXPECT_FALSE(large->memory_mapped());
}

TEST_F(DeviceMemoryTest, TheDeviceCopiesThroughMappedPagesExactly) {
  Context& ctx = *ctx_;
  ctx.set_mapped_memory_min_bytes(1);  // every buffer and image, the staging ones too
  constexpr uint32_t kW = 1024, kH = 600;
  std::vector<uint32_t> texels(kW * kH);
  for (size_t i = 0; i < texels.size(); ++i) texels[i] = static_cast<uint32_t>(i * 2654435761u);
  absl::StatusOr<Image> image = Image::Create(ctx, kW, kH, VK_FORMAT_R32_UINT, kCopyUsage);
  ASSERT_TRUE(image.ok()) << image.status();
  ASSERT_TRUE(image->memory_mapped());
  ASSERT_TRUE(
      UploadImage(ctx, *image, texels.data(), texels.size() * 4, VK_IMAGE_LAYOUT_GENERAL).ok());
  std::vector<uint32_t> back(texels.size(), 0);
  ASSERT_TRUE(DownloadImage(ctx, *image, VK_IMAGE_LAYOUT_GENERAL, VK_PIPELINE_STAGE_2_TRANSFER_BIT,
                            back.data(), back.size() * 4)
                  .ok());
  EXPECT_EQ(back, texels);

  absl::StatusOr<Buffer> buffer =
      Buffer::Create(ctx, 3 * kMiB + 123, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
  ASSERT_TRUE(buffer.ok()) << buffer.status();
  ASSERT_TRUE(buffer->memory_mapped());
  const std::vector<uint8_t> bytes(3 * kMiB + 123, 0xa5);
  buffer->Upload(bytes.data(), bytes.size());
  std::vector<uint8_t> read(bytes.size(), 0);
  buffer->Download(read.data(), read.size());
  EXPECT_EQ(read, bytes);
}

}  // namespace
}  // namespace cloudgi::gpu
