// LightmapSpill (server/bake/lightmap_spill.h): a tiled bake's finished lightmaps wait in a
// temporary file and come back bit for bit, whatever order they are read in.
#include "server/bake/lightmap_spill.h"

#include <gtest/gtest.h>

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
  absl::StatusOr<LightmapSpill> spill = LightmapSpill::Create();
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
}

}  // namespace
}  // namespace cloudgi
