// SurfelCache (server/bake/surfel_cache.h): a tiled bake's fine surfels between the tiles that
// need them; those that wait in its file come back bit for bit.
#include "server/bake/surfel_cache.h"

#include <gtest/gtest.h>

#include <cstring>
#include <vector>

namespace cloudgi {
namespace {

// `n` surfels whose every field differs, and every third one coarse.
ModelSurfels Made(size_t n, float seed) {
  ModelSurfels m;
  for (size_t i = 0; i < n; ++i) {
    const float f = seed + 0.37f * static_cast<float>(i);
    Surfel s;
    s.position = glm::vec3(f, -2.0f * f, f * f);
    s.normal = glm::normalize(glm::vec3(1.0f, f, 0.5f));
    s.area = 0.01f + f;
    s.albedo = glm::vec3(0.1f, 0.2f, 0.3f) * f;
    s.emission = glm::vec3(f, 0.0f, 1e-7f);
    s.radiosity = glm::vec3(1e5f * f);
    m.surfels.push_back(s);
    m.direct.push_back(glm::vec3(3.0f * f, f, 1.0f / (1.0f + f)));
    m.coarse.push_back(i % 3 == 0);
  }
  return m;
}

void ExpectSame(const ModelSurfels& a, const ModelSurfels& b) {
  ASSERT_EQ(a.surfels.size(), b.surfels.size());
  EXPECT_EQ(std::memcmp(a.surfels.data(), b.surfels.data(), a.surfels.size() * sizeof(Surfel)), 0);
  ASSERT_EQ(a.direct.size(), b.direct.size());
  EXPECT_EQ(std::memcmp(a.direct.data(), b.direct.data(), a.direct.size() * sizeof(glm::vec3)), 0);
  EXPECT_EQ(a.coarse, b.coarse);
}

TEST(SurfelCacheTest, SpilledModelsComeBackBitForBit) {
  SurfelCache cache;
  const std::vector<ModelSurfels> made = {Made(5, 0.5f), Made(0, 1.0f), Made(1000, 2.0f)};
  for (size_t m = 0; m < made.size(); ++m) cache.Put(m * 7, made[m]);
  // 0 and 14 wait in the file, 7 (empty) stays; spilling a model not here changes nothing.
  ASSERT_TRUE(cache.Settle({}, {0, 14, 3}).ok());
  EXPECT_EQ(cache.resident(), 1u);
  EXPECT_EQ(cache.spilled(), 2u);
  for (const size_t m : {14u, 0u, 7u}) {
    absl::StatusOr<const ModelSurfels*> back = cache.Find(m);
    ASSERT_TRUE(back.ok()) << back.status();
    ASSERT_NE(*back, nullptr) << m;
    ExpectSame(**back, made[m / 7]);
  }
  EXPECT_EQ(cache.resident(), 3u);  // read back, they are resident again
  EXPECT_EQ(cache.spilled(), 0u);
  // Spilled a second time, each goes to the file's end and comes back as well.
  ASSERT_TRUE(cache.Settle({}, {14}).ok());
  absl::StatusOr<const ModelSurfels*> again = cache.Find(14);
  ASSERT_TRUE(again.ok()) << again.status();
  ASSERT_NE(*again, nullptr);
  ExpectSame(**again, made[2]);
}

TEST(SurfelCacheTest, ReleasedModelsAreGoneFromMemoryAndFile) {
  SurfelCache cache;
  cache.Put(1, Made(3, 0.0f));
  cache.Put(2, Made(4, 1.0f));
  ASSERT_TRUE(cache.Settle({}, {2}).ok());
  ASSERT_TRUE(cache.Settle({1, 2}, {}).ok());
  EXPECT_EQ(cache.resident(), 0u);
  EXPECT_EQ(cache.spilled(), 0u);
  for (const size_t m : {1u, 2u, 3u}) {
    absl::StatusOr<const ModelSurfels*> none = cache.Find(m);
    ASSERT_TRUE(none.ok()) << none.status();
    EXPECT_EQ(*none, nullptr) << m;
  }
}

TEST(SurfelCacheTest, AModelWhoseFieldsDisagreeIsAnInternalErrorNamingIt) {
  SurfelCache cache;
  ModelSurfels bad = Made(3, 0.0f);
  bad.direct.pop_back();
  cache.Put(42, bad);
  const absl::Status s = cache.Settle({}, {42});
  EXPECT_EQ(s.code(), absl::StatusCode::kInternal);
  EXPECT_NE(s.message().find("model 42"), std::string::npos) << s;
}

}  // namespace
}  // namespace cloudgi
