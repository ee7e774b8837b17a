// The far field a tile sees the world beyond its margin through (far_field.h), the coarse cloud
// parked in a file through the tiles (parked_cloud.h) and the heap settings of a tiled bake
// (free_heap.h): CPU only.
#include "server/bake/far_field.h"

#include <gtest/gtest.h>
#include <malloc.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "server/bake/free_heap.h"
#include "server/bake/indirect.h"
#include "server/bake/parked_cloud.h"

namespace cloudgi {
namespace {

// The far field of any cloud leaves out the surfels it is told to skip (those found inside
// closed geometry in a coarse solve's earlier bounce), as it leaves out near models.
TEST(FarFieldTest, SkippedSurfelsAreLeftOut) {
  std::vector<Surfel> surfels(3);
  for (size_t i = 0; i < surfels.size(); ++i) {
    surfels[i].position = glm::vec3(100.0f + 10.0f * static_cast<float>(i), 0, 0);
    surfels[i].normal = glm::vec3(0, 1, 0);
    surfels[i].area = 1.0f;
  }
  const std::vector<int32_t> models = {0, 1, 1};
  const std::vector<glm::vec3> b = {glm::vec3(1), glm::vec3(2), glm::vec3(4)};
  const std::vector<bool> skip = {false, false, true}, near = {false, false};
  const Bounds receivers{{0, 0, 0}, {1, 1, 1}};
  const FarField all = MergeFarField(surfels, models, {b}, nullptr, near, receivers, 0.0f);
  ASSERT_EQ(all.surfels.size(), 3u);  // ratio 0: every surfel as it is
  const FarField some = MergeFarField(surfels, models, {b}, &skip, near, receivers, 0.0f);
  ASSERT_EQ(some.surfels.size(), 2u);
  EXPECT_EQ(some.radiosity[0], (std::vector<glm::vec3>{glm::vec3(1), glm::vec3(2)}));
  const FarField none = MergeFarField(surfels, models, {b}, &skip, {true, true}, receivers);
  EXPECT_TRUE(none.surfels.empty());
}

// A 200 m ground strip (model 1) and a wall (model 2) seen from a tile at the origin, whose own
// model 0 must not appear in its far field.
TEST(FarFieldTest, ClustersGrowWithDistanceKeepPowerAndNeverMixAxes) {
  CoarseCloud coarse;
  coarse.radiosity.resize(2);
  auto add = [&](glm::vec3 p, glm::vec3 n, int32_t model, float b) {
    Surfel s;
    s.position = p;
    s.normal = n;
    s.area = 1.0f;  // 1 m spacing
    s.albedo = glm::vec3(0.5f);
    coarse.surfels.push_back(s);
    coarse.models.push_back(model);
    coarse.radiosity[0].push_back(glm::vec3(b, 2 * b, 3 * b));
    coarse.radiosity[1].push_back(glm::vec3(0.5f * b));
  };
  for (int x = 0; x < 200; ++x) {
    for (int z = 0; z < 10; ++z) {
      add({x + 0.5f, 0.0f, z + 0.5f}, {0, 1, 0}, x < 2 ? 0 : 1, 1.0f + 0.01f * x);
    }
  }
  for (int y = 0; y < 10; ++y) {
    for (int z = 0; z < 10; ++z) add({150.0f, y + 0.5f, z + 0.5f}, {-1, 0, 0}, 2, 7.0f);
  }
  const std::vector<bool> near = {true, false, false};
  const Bounds receivers{{0, 0, 0}, {2, 1, 10}};
  const FarField far = MergeFarField(coarse.View(), near, receivers, 0.1f);
  ASSERT_EQ(far.radiosity.size(), 2u);
  ASSERT_EQ(far.radiosity[0].size(), far.surfels.size());

  // Power (Σ area · B) per bounce and per facing is kept; model 0 is gone.
  glm::dvec3 power_in[2][2] = {}, power_out[2][2] = {};
  for (size_t i = 0; i < coarse.surfels.size(); ++i) {
    if (coarse.models[i] == 0) continue;
    const int wall = coarse.surfels[i].normal.x < 0;
    for (int k = 0; k < 2; ++k) power_in[k][wall] += glm::dvec3(coarse.radiosity[k][i]);
  }
  double ground_area = 0;
  for (size_t i = 0; i < far.surfels.size(); ++i) {
    const Surfel& s = far.surfels[i];
    // A cluster is either all ground (+y) or all wall (−x): no tilted mixture.
    ASSERT_TRUE(s.normal == glm::vec3(0, 1, 0) || s.normal == glm::vec3(-1, 0, 0)) << i;
    const int wall = s.normal.x < 0;
    if (!wall) ground_area += s.area;
    EXPECT_GE(s.position.x, 2.0f) << "model 0 is the tile's own";
    for (int k = 0; k < 2; ++k) {
      power_out[k][wall] += double{s.area} * glm::dvec3(far.radiosity[k][i]);
    }
  }
  EXPECT_NEAR(ground_area, 198 * 10, 1e-2);
  for (int k = 0; k < 2; ++k) {
    for (int wall = 0; wall < 2; ++wall) {
      for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(power_out[k][wall][c], power_in[k][wall][c], 1e-5 * power_in[k][wall][c]);
      }
    }
  }
  // Within 20 m (cells of 2 m = 0.1 x 20 m) surfels stay as they are; further out each cluster
  // is no wider than a tenth of its distance, so far fewer surfels reach the gather.
  for (const Surfel& s : far.surfels) {
    const float d = s.position.x - receivers.hi.x;
    if (d < 19.0f) {
      EXPECT_FLOAT_EQ(s.area, 1.0f) << s.position.x;
    }
    if (s.normal.y > 0) {
      EXPECT_LE(std::sqrt(s.area), std::max(1.0f, 0.1f * d)) << d;
    }
  }
  EXPECT_LT(far.surfels.size(), coarse.surfels.size() / 4);
  // Deterministic.
  const FarField again = MergeFarField(coarse.View(), near, receivers, 0.1f);
  ASSERT_EQ(again.surfels.size(), far.surfels.size());
  for (size_t i = 0; i < far.surfels.size(); ++i) {
    EXPECT_EQ(again.surfels[i].position, far.surfels[i].position);
  }
}

// A tiled bake gives a block of 512 KiB or more that the heap's free space cannot hold pages of
// its own rather than growing the heap for it, whatever glibc's dynamic threshold had risen to
// (free_heap.h): freed, it leaves no resident hole.
TEST(FreeHeapTest, LargeBlocksGetPagesOfTheirOwnInATiledBake) {
  // Through a volatile pointer, so that the compiler keeps each unused malloc and free.
  void* (*volatile allocate)(size_t) = std::malloc;
  // A freed 8 MiB block raises glibc's default threshold to 8 MiB (no tiled bake has run in this
  // test binary, which would have fixed it).
  void* big = allocate(size_t{8} << 20);
  ASSERT_NE(big, nullptr);
  std::free(big);
  const auto mapped_blocks = [] { return mallinfo2().hblks; };
  const size_t before = mapped_blocks();
  GiveLargeBlocksOwnPages(false);  // an untiled bake leaves the process's setting alone
  malloc_trim(0);                  // no free space in the heap that could hold the block
  // 2 MiB: over the threshold and larger than any free space this test process's heap holds.
  const size_t bytes = size_t{2} << 20;
  void* a = allocate(bytes);
  EXPECT_EQ(mapped_blocks(), before) << "the heap grows under the raised default threshold";
  std::free(a);
  malloc_trim(0);
  GiveLargeBlocksOwnPages(true);
  void* b = allocate(bytes);
  EXPECT_EQ(mapped_blocks(), before + 1) << "pages of its own";
  void* c = allocate(kOwnPagesBlockBytes / 2);
  EXPECT_EQ(mapped_blocks(), before + 1) << "a smaller block stays in the heap";
  std::free(c);
  std::free(b);
  EXPECT_EQ(mapped_blocks(), before) << "unmapped when freed";
}

// Between a tiled bake's models the heap goes back to the kernel only once the process has grown
// by kRegrowthTrimBytes since the last time (free_heap.h).
TEST(FreeHeapTest, GivesTheHeapBackOnlyOnceTheProcessHasGrown) {
  void* (*volatile allocate)(size_t) = std::malloc;
  // free() itself never gives the heap's top back here, as in a fragmented heap it cannot.
  ASSERT_EQ(mallopt(M_TRIM_THRESHOLD, 1 << 30), 1);
  const auto churn = [&](size_t bytes) {  // touches `bytes` of heap, then frees it
    std::vector<void*> blocks;
    for (size_t done = 0; done < bytes; done += size_t{64} << 10) {
      blocks.push_back(allocate(size_t{64} << 10));
      ASSERT_NE(blocks.back(), nullptr);
      std::memset(blocks.back(), 1, size_t{64} << 10);
    }
    for (void* b : blocks) std::free(b);
  };
  ASSERT_GT(ResidentBytes(), 0u);
  ReturnFreeHeapIfGrown(true);  // the mark: the process as it is now
  churn(size_t{1} << 20);       // under the step: kept
  const size_t small = ResidentBytes();
  ReturnFreeHeapIfGrown(true);
  EXPECT_GE(ResidentBytes() + (size_t{256} << 10), small) << "given back under the step";
  churn(size_t{16} << 20);
  const size_t grown = ResidentBytes();
  ReturnFreeHeapIfGrown(false);  // an untiled bake never trims
  EXPECT_GE(ResidentBytes() + (size_t{256} << 10), grown) << "an untiled bake gave it back";
  ReturnFreeHeapIfGrown(true);
  EXPECT_LE(ResidentBytes() + (size_t{12} << 20), grown) << "not given back";
  mallopt(M_TRIM_THRESHOLD, 128 << 10);  // glibc's default
}

// A tiled bake parks its coarse cloud in a file through the tiles (parked_cloud.h): mapped back,
// it is the cloud's RawBytes, and the far field merged from it is the in-memory one bit for bit.
TEST(FarFieldTest, AParkedCloudMapsBackBitForBit) {
  CoarseCloud coarse;
  coarse.radiosity.resize(2);
  for (int i = 0; i < 5000; ++i) {
    Surfel s;
    s.position = glm::vec3(0.37f * static_cast<float>(i % 611), 0.0f, 0.91f * (i / 611));
    s.normal = i % 3 ? glm::vec3(0, 1, 0) : glm::vec3(1, 0, 0);
    s.area = 1.0f + 0.001f * static_cast<float>(i % 7);
    s.albedo = glm::vec3(0.1f * static_cast<float>(i % 9));
    coarse.surfels.push_back(s);
    coarse.models.push_back(i % 5);
    coarse.radiosity[0].push_back(glm::vec3(static_cast<float>(i) / 3.0f));
    coarse.radiosity[1].push_back(glm::vec3(static_cast<float>(i % 13) / 7.0f));
  }
  const std::string bytes = coarse.RawBytes();
  const std::vector<bool> near = {true, false, false, false, false};
  const Bounds receivers{{0, 0, 0}, {10, 1, 10}};
  const FarField want = MergeFarField(coarse.View(), near, receivers, 0.1f);

  absl::StatusOr<ParkedCloud> parked = ParkedCloud::Park(coarse);
  ASSERT_TRUE(parked.ok()) << parked.status();
  EXPECT_EQ(parked->surfels(), 5000u);
  EXPECT_EQ(parked->bounces(), 2u);
  absl::StatusOr<ParkedCloud::Mapped> mapped = parked->Map();
  ASSERT_TRUE(mapped.ok()) << mapped.status();
  ASSERT_EQ(mapped->file.size(), bytes.size());
  EXPECT_EQ(std::string(mapped->file.data(), mapped->file.size()), bytes);
  const FarField got = MergeFarField(mapped->view, near, receivers, 0.1f);
  ASSERT_EQ(got.surfels.size(), want.surfels.size());
  ASSERT_EQ(got.radiosity.size(), 2u);
  EXPECT_EQ(0, std::memcmp(got.surfels.data(), want.surfels.data(),
                           want.surfels.size() * sizeof(Surfel)));
  for (size_t k = 0; k < 2; ++k) EXPECT_EQ(got.radiosity[k], want.radiosity[k]) << k;

  // An empty cloud (a world of one tile's models) parks and maps to nothing.
  absl::StatusOr<ParkedCloud> empty = ParkedCloud::Park(CoarseCloud{});
  ASSERT_TRUE(empty.ok()) << empty.status();
  absl::StatusOr<ParkedCloud::Mapped> none = empty->Map();
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_TRUE(none->view.surfels.empty());
  EXPECT_TRUE(MergeFarField(none->view, {}, receivers).surfels.empty());

  // A cloud whose bounces or model indices do not match its surfels is a programmer's error,
  // reported.
  CoarseCloud bad = coarse;
  bad.radiosity[1].pop_back();
  EXPECT_EQ(ParkedCloud::Park(bad).status().code(), absl::StatusCode::kInternal);
  bad = coarse;
  bad.models.pop_back();
  EXPECT_EQ(ParkedCloud::Park(bad).status().code(), absl::StatusCode::kInternal);
}

}  // namespace
}  // namespace cloudgi
