// LightmapSpill (server/bake/lightmap_spill.h): a tiled bake's finished lightmaps and record
// entries wait in a temporary file and come back bit for bit, whatever order they are read in.
#include "server/bake/lightmap_spill.h"

#include <gtest/gtest.h>

#include <cstring>
#include <vector>

namespace cloudgi {
namespace {

Lightmap Ramp(const char* id, int w, int h, float scale) {
  Lightmap lm;
  lm.model_id = id;
  lm.width = w;
  lm.height = h;
  lm.texels.resize(size_t(w) * h * 3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) lm.Set(x, y, glm::vec3(x, y, x * y) * scale + 0.001f);
  }
  return lm;
}

TEST(LightmapSpillTest, LightmapsComeBackBitForBit) {
  absl::StatusOr<LightmapSpill> spill = LightmapSpill::Create(21);
  ASSERT_TRUE(spill.ok()) << spill.status();
  const std::vector<Lightmap> made = {Ramp("a", 4, 4, 1.0f), Ramp("b", 33, 7, 0.01f),
                                      Ramp("c", 1, 1, 1e4f)};
  for (size_t i = 0; i < made.size(); ++i) ASSERT_TRUE(spill->Put(i * 10, made[i]).ok());
  EXPECT_TRUE(spill->Has(10));
  EXPECT_FALSE(spill->Has(1));
  for (const size_t i : {2u, 0u, 1u, 2u}) {  // any order, and more than once
    absl::StatusOr<Lightmap> back = spill->Get(i * 10);
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_EQ(back->model_id, made[i].model_id);
    EXPECT_EQ(back->width, made[i].width);
    EXPECT_EQ(back->height, made[i].height);
    EXPECT_EQ(back->texels, made[i].texels);
  }
  const absl::StatusOr<Lightmap> missing = spill->Get(1);
  EXPECT_FALSE(missing.ok());
  // An index past the models planned is refused, and nothing kept is lost.
  const absl::Status past = spill->Put(21, made[0]);
  EXPECT_EQ(past.code(), absl::StatusCode::kInternal) << past;
  EXPECT_NE(past.message().find("21"), absl::string_view::npos) << past;
  EXPECT_FALSE(spill->Has(21));
  EXPECT_TRUE(spill->Get(20).ok());
}

RecordedModel Entry(int surfels, int bounces, float seed) {
  RecordedModel m;
  m.bounds = {glm::vec3(seed, -1.0f, 2.0f), glm::vec3(seed + 3.0f, 4.5f, 7.25f)};
  m.mean_irradiance = 0.1 * seed;
  m.reuse_bound = 1e-3 * seed;
  m.baked_in = surfels > 1 ? "rev-7" : "";
  m.radiosity.resize(bounces);
  for (int i = 0; i < surfels; ++i) {
    Surfel s;
    s.position = glm::vec3(i, seed, -i) * 0.37f;
    s.normal = glm::normalize(glm::vec3(1.0f, i, seed));
    s.area = 0.01f * (i + 1);
    s.albedo = glm::vec3(0.5f, 0.25f, seed / 8);
    s.emission = glm::vec3(i == 0 ? 3.0f : 0.0f);
    s.radiosity = glm::vec3(1.0f / (i + 3));
    m.surfels.push_back(s);
    m.hidden.push_back(i % 3 == 0);
    for (int k = 0; k < bounces; ++k) m.radiosity[k].push_back(glm::vec3(k, i, seed) / 7.0f);
    m.indirect.push_back(glm::vec3(seed / (i + 1)));
    m.drift.push_back(1e-4f * i);
  }
  return m;
}

TEST(LightmapSpillTest, RecordEntriesComeBackBitForBit) {
  absl::StatusOr<LightmapSpill> spill = LightmapSpill::Create(4);
  ASSERT_TRUE(spill.ok()) << spill.status();
  const std::vector<RecordedModel> made = {Entry(5, 2, 1.5f), Entry(0, 1, 2.0f), Entry(1, 3, 4.0f)};
  ASSERT_TRUE(spill->Put(0, Ramp("m0", 2, 2, 1.0f)).ok());  // lightmaps and entries interleave
  for (size_t i = 0; i < made.size(); ++i) {
    ASSERT_TRUE(spill->PutRecord(i, "m" + std::to_string(i), made[i]).ok());
  }
  EXPECT_TRUE(spill->HasRecord(2));
  EXPECT_FALSE(spill->HasRecord(3));
  EXPECT_FALSE(spill->Has(1));  // an entry is not a lightmap
  for (const size_t i : {2u, 0u, 1u, 0u}) {
    absl::StatusOr<RecordedModel> back = spill->GetRecord(i);
    ASSERT_TRUE(back.ok()) << back.status();
    const RecordedModel& a = made[i];
    EXPECT_EQ(back->bounds.lo, a.bounds.lo);
    EXPECT_EQ(back->bounds.hi, a.bounds.hi);
    EXPECT_EQ(back->mean_irradiance, a.mean_irradiance);
    EXPECT_EQ(back->reuse_bound, a.reuse_bound);
    EXPECT_EQ(back->baked_in, a.baked_in);
    ASSERT_EQ(back->surfels.size(), a.surfels.size());
    EXPECT_EQ(
        std::memcmp(back->surfels.data(), a.surfels.data(), a.surfels.size() * sizeof(Surfel)), 0);
    EXPECT_EQ(back->hidden, a.hidden);
    EXPECT_EQ(back->radiosity, a.radiosity);
    EXPECT_EQ(back->indirect, a.indirect);
    EXPECT_EQ(back->drift, a.drift);
  }
  absl::StatusOr<Lightmap> lm = spill->Get(0);
  ASSERT_TRUE(lm.ok()) << lm.status();
  EXPECT_EQ(lm->model_id, "m0");
  EXPECT_FALSE(spill->GetRecord(3).ok());
}

}  // namespace
}  // namespace cloudgi
