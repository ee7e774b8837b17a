// The game level of bench/city_scene.h as the tiled and incremental bake tests use it: at
// 4 texels/m with 2 x 2 super-sampling, `bounces` bounces and a blue sky (cd/m²).
#ifndef CLOUDGI_TESTS_BAKE_LEVEL_H_
#define CLOUDGI_TESTS_BAKE_LEVEL_H_

#include <gtest/gtest.h>

#include "bench/city_scene.h"
#include "server/bake/bake.h"

namespace cloudgi {

inline BakeInput SkyLitLevel(CityOptions o, int bounces) {
  o.texel_density = 4.0f;
  o.supersample = 2;
  absl::StatusOr<BakeInput> in = MakeCityScene(o);
  EXPECT_TRUE(in.ok()) << in.status();
  if (!in.ok()) return BakeInput();
  in->settings.bounces = bounces;
  in->scene.environment.sky_radiance = glm::vec3(300.0f, 350.0f, 420.0f);
  return *std::move(in);
}

}  // namespace cloudgi

#endif  // CLOUDGI_TESTS_BAKE_LEVEL_H_
