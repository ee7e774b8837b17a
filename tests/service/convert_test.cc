#include "server/service/convert.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <functional>

namespace cloudgi {
namespace {

using ::testing::HasSubstr;

Scene SampleScene() {
  Scene s;
  Model m;
  m.id = "Root/Floor";
  m.name = "FloorMesh";
  m.mesh = DigestOf("mesh bytes");
  m.material_ids = {"White", ""};
  m.world[3] = glm::vec4(1, 2, 3, 1);
  m.lightmap_size = 64;
  m.texel_density = 8;
  m.casts_shadows = false;
  s.models[m.id] = m;
  Material mat;
  mat.id = "White";
  mat.base_color_factor = glm::vec4(0.8f, 0.7f, 0.6f, 1.0f);
  mat.base_color_texture = DigestOf("png");
  mat.emissive_factor = glm::vec3(0.5f, 0.0f, 0.0f);
  mat.emissive_strength = 4.0f;
  mat.alpha_mode = AlphaMode::kMask;
  mat.alpha_cutoff = 0.25f;
  mat.double_sided = true;
  s.materials[mat.id] = mat;
  Light spot;
  spot.id = "Spot";
  spot.type = LightType::kSpot;
  spot.color = glm::vec3(1, 0.5f, 0.25f);
  spot.intensity = 100;
  spot.range = 10;
  spot.inner_cone_angle = 0.2f;
  spot.outer_cone_angle = 0.5f;
  spot.position = glm::vec3(0, 3, 0);
  spot.direction = glm::vec3(0, -1, 0);
  s.lights[spot.id] = spot;
  s.environment.sky_radiance = glm::vec3(0.1f, 0.2f, 0.3f);
  return s;
}

TEST(ConvertTest, SceneRoundTrip) {
  const Scene s = SampleScene();
  const std::vector<v1::Entity> entities = SceneToEntities(s);
  ASSERT_EQ(entities.size(), 4u);
  // Sorted by (kind, id) = by EntityKey.
  for (size_t i = 1; i < entities.size(); ++i) {
    EXPECT_LT(EntityKey(RefOf(entities[i - 1])), EntityKey(RefOf(entities[i])));
  }
  auto back = EntitiesToScene(entities);
  ASSERT_TRUE(back.ok()) << back.status();
  const Model& m = back->models.at("Root/Floor");
  EXPECT_EQ(m.name, "FloorMesh");
  EXPECT_EQ(m.mesh, s.models.at("Root/Floor").mesh);
  EXPECT_EQ(m.material_ids, s.models.at("Root/Floor").material_ids);
  EXPECT_EQ(m.world, s.models.at("Root/Floor").world);
  EXPECT_EQ(m.lightmap_size, 64);
  EXPECT_EQ(m.texel_density, 8);
  EXPECT_FALSE(m.casts_shadows);
  const Material& mat = back->materials.at("White");
  EXPECT_EQ(mat.base_color_factor, glm::vec4(0.8f, 0.7f, 0.6f, 1.0f));
  EXPECT_EQ(mat.base_color_texture, DigestOf("png"));
  EXPECT_TRUE(mat.emissive_texture.empty());
  EXPECT_EQ(mat.emissive_strength, 4.0f);
  EXPECT_EQ(mat.alpha_mode, AlphaMode::kMask);
  EXPECT_EQ(mat.alpha_cutoff, 0.25f);
  EXPECT_TRUE(mat.double_sided);
  const Light& l = back->lights.at("Spot");
  EXPECT_EQ(l.type, LightType::kSpot);
  EXPECT_EQ(l.color, glm::vec3(1, 0.5f, 0.25f));
  EXPECT_EQ(l.outer_cone_angle, 0.5f);
  EXPECT_EQ(l.direction, glm::vec3(0, -1, 0));
  EXPECT_EQ(back->environment.sky_radiance, glm::vec3(0.1f, 0.2f, 0.3f));
}

TEST(ConvertTest, DigestsAreDeterministicAndSensitive) {
  const Scene s = SampleScene();
  const v1::Entity a = SceneToEntities(s)[3];
  EXPECT_EQ(EntityDigest(a), EntityDigest(SceneToEntities(s)[3]));
  EXPECT_TRUE(IsValidHash(EntityDigest(a)));
  v1::Entity b = a;
  b.mutable_model()->set_lightmap_size(32);
  EXPECT_NE(EntityDigest(a), EntityDigest(b));
  EXPECT_EQ(EntityKey(RefOf(a)), "model/Root/Floor");
  const std::vector<Digest> blobs = BlobsOf(SceneToEntities(s)[2]);  // the material
  ASSERT_EQ(blobs.size(), 1u);
  EXPECT_EQ(blobs[0], DigestOf("png"));
}

struct BadCase {
  const char* name;
  std::function<void(v1::Entity&)> mutate;
  const char* want;  // substring of the error
};

TEST(ConvertTest, EveryBadFieldNamesEntityAndField) {
  const std::vector<v1::Entity> good = SceneToEntities(SampleScene());
  // Index: 0 environment, 1 light, 2 material, 3 model.
  const std::vector<std::pair<int, BadCase>> cases = {
      {3,
       {"world size",
        [](v1::Entity& e) { e.mutable_model()->mutable_world()->mutable_m()->Resize(3, 0); },
        "model 'Root/Floor': field world: expected 16 floats, got 3"}},
      {3,
       {"world nan", [](v1::Entity& e) { e.mutable_model()->mutable_world()->set_m(5, NAN); },
        "model 'Root/Floor': field world[5]: expected a finite number"}},
      {3,
       {"mesh digest", [](v1::Entity& e) { e.mutable_model()->mutable_mesh()->set_hash("xyz"); },
        "model 'Root/Floor': field mesh: digest hash 'xyz'"}},
      {3,
       {"lightmap size", [](v1::Entity& e) { e.mutable_model()->set_lightmap_size(-4); },
        "model 'Root/Floor': field lightmap_size"}},
      {3,
       {"density", [](v1::Entity& e) { e.mutable_model()->set_texel_density(-1); },
        "model 'Root/Floor': field texel_density: must be >= 0"}},
      {3,
       {"empty id", [](v1::Entity& e) { e.mutable_model()->set_id(""); },
        "model with an empty id"}},
      {2,
       {"base colour",
        [](v1::Entity& e) { e.mutable_material()->mutable_base_color_factor()->Resize(2, 0); },
        "material 'White': field base_color_factor: expected 4 floats, got 2"}},
      {2,
       {"alpha cutoff", [](v1::Entity& e) { e.mutable_material()->set_alpha_cutoff(1.5f); },
        "material 'White': field alpha_cutoff: must be in [0, 1]"}},
      {2,
       {"alpha mode",
        [](v1::Entity& e) { e.mutable_material()->set_alpha_mode(static_cast<v1::AlphaMode>(7)); },
        "material 'White': field alpha_mode"}},
      {2,
       {"emissive", [](v1::Entity& e) { e.mutable_material()->set_emissive_factor(0, -1); },
        "material 'White': field emissive_factor[0]"}},
      {2,
       {"strength", [](v1::Entity& e) { e.mutable_material()->set_emissive_strength(INFINITY); },
        "material 'White': field emissive_strength"}},
      {1,
       {"intensity", [](v1::Entity& e) { e.mutable_light()->set_intensity(-3); },
        "light 'Spot': field intensity: must be >= 0"}},
      {1,
       {"range", [](v1::Entity& e) { e.mutable_light()->set_range(NAN); },
        "light 'Spot': field range"}},
      {1,
       {"cone order", [](v1::Entity& e) { e.mutable_light()->set_inner_cone_angle(0.6f); },
        "light 'Spot': field inner_cone_angle: must be < outer_cone_angle"}},
      {1,
       {"cone max", [](v1::Entity& e) { e.mutable_light()->set_outer_cone_angle(2.0f); },
        "light 'Spot': field outer_cone_angle: must be in [0, 1.5708]"}},
      {1,
       {"direction", [](v1::Entity& e) { e.mutable_light()->mutable_direction()->set_y(-3); },
        "light 'Spot': field direction: must be a unit vector"}},
      {1,
       {"colour", [](v1::Entity& e) { e.mutable_light()->mutable_color()->set_z(-1); },
        "light 'Spot': field color.z"}},
      {0,
       {"sky", [](v1::Entity& e) { e.mutable_environment()->mutable_sky_radiance()->set_x(NAN); },
        "environment 'environment': field sky_radiance.x"}},
  };
  for (const auto& [index, c] : cases) {
    std::vector<v1::Entity> entities = good;
    c.mutate(entities[index]);
    const absl::Status one = ValidateEntity(entities[index]);
    EXPECT_EQ(one.code(), absl::StatusCode::kInvalidArgument) << c.name;
    EXPECT_THAT(std::string(one.message()), HasSubstr(c.want)) << c.name;
    const absl::Status all = EntitiesToScene(entities).status();
    EXPECT_THAT(std::string(all.message()), HasSubstr(c.want)) << c.name;
  }
}

TEST(ConvertTest, CrossReferencesAreChecked) {
  std::vector<v1::Entity> entities = SceneToEntities(SampleScene());
  entities.push_back(entities[3]);
  EXPECT_THAT(std::string(EntitiesToScene(entities).status().message()),
              HasSubstr("duplicate entity 'model/Root/Floor'"));
  entities.pop_back();
  entities[3].mutable_model()->set_material_ids(0, "Missing");
  EXPECT_THAT(std::string(EntitiesToScene(entities).status().message()),
              HasSubstr("model 'Root/Floor': field material_ids[0]: unknown material 'Missing'"));
  EXPECT_EQ(ValidateEntity(v1::Entity()).code(), absl::StatusCode::kInvalidArgument);
}

TEST(ConvertTest, SettingsDefaultsAndLimits) {
  auto s = FromProto(v1::BakeSettings());
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->texel_density, BakeSettings::kDefaultTexelDensity);
  EXPECT_EQ(s->min_size, BakeSettings::kDefaultMinSize);
  EXPECT_EQ(s->max_size, BakeSettings::kDefaultMaxSize);
  EXPECT_EQ(s->supersample, BakeSettings::kDefaultSupersample);
  BakeSettings custom;
  custom.resolution = 32;
  custom.texel_density = 4;
  auto back = FromProto(ToProto(custom));
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->resolution, 32);
  EXPECT_EQ(back->texel_density, 4);
  v1::BakeSettings bad;
  bad.set_resolution(100000);
  EXPECT_THAT(std::string(FromProto(bad).status().message()), HasSubstr("field resolution"));
  bad = v1::BakeSettings();
  bad.set_min_size(512);
  bad.set_max_size(64);
  EXPECT_THAT(std::string(FromProto(bad).status().message()), HasSubstr("field min_size"));
  bad = v1::BakeSettings();
  bad.set_texel_density(NAN);
  EXPECT_THAT(std::string(FromProto(bad).status().message()), HasSubstr("field texel_density"));
}

TEST(ConvertTest, SunShadowCacheSizeRoundTripsInMebibytes) {
  auto s = FromProto(v1::BakeSettings());
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->sun_shadow_cache_bytes, BakeSettings::kDefaultSunShadowCacheBytes);
  BakeSettings custom;
  custom.sun_shadow_cache_bytes = int64_t{96} << 20;
  EXPECT_EQ(ToProto(custom).sun_shadow_cache_mb(), 96);
  auto back = FromProto(ToProto(custom));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->sun_shadow_cache_bytes, int64_t{96} << 20);
  v1::BakeSettings bad;
  bad.set_sun_shadow_cache_mb(4);
  EXPECT_THAT(std::string(FromProto(bad).status().message()),
              HasSubstr("field sun_shadow_cache_mb"));
}

TEST(ConvertTest, TileSettingsRoundTripAndAreChecked) {
  BakeSettings custom;
  custom.tile_size = 64.0f;
  custom.tile_margin = 16.0f;
  auto back = FromProto(ToProto(custom));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->tile_size, 64.0f);
  EXPECT_EQ(back->tile_margin, 16.0f);
  for (const float bad_value : {-1.0f, 2e6f, NAN}) {
    v1::BakeSettings bad;
    bad.set_tile_size(bad_value);
    EXPECT_THAT(std::string(FromProto(bad).status().message()), HasSubstr("field tile_size"));
    v1::BakeSettings bad_margin;
    bad_margin.set_tile_margin(bad_value);
    EXPECT_THAT(std::string(FromProto(bad_margin).status().message()),
                HasSubstr("field tile_margin"));
  }
}

TEST(ConvertTest, MemoryBudgetRoundTripsInMibAndIsChecked) {
  BakeSettings custom;
  custom.memory_budget_bytes = int64_t{6} << 30;
  auto back = FromProto(ToProto(custom));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->memory_budget_bytes, int64_t{6} << 30);
  EXPECT_EQ(FromProto(v1::BakeSettings())->memory_budget_bytes, 0);  // the server's default
  for (const int64_t bad_value : {int64_t{-1}, int64_t{63}, int64_t{1} << 25}) {
    v1::BakeSettings bad;
    bad.set_memory_budget_mb(bad_value);
    EXPECT_THAT(std::string(FromProto(bad).status().message()),
                HasSubstr("field memory_budget_mb"));
  }
}

TEST(ConvertTest, IndirectResolutionScaleRoundTripsAndIsChecked) {
  auto s = FromProto(v1::BakeSettings());
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->indirect_resolution_scale, BakeSettings::kDefaultIndirectResolutionScale);
  BakeSettings custom;
  custom.indirect_resolution_scale = 0.5f;
  custom.bounces = 16;
  auto back = FromProto(ToProto(custom));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->indirect_resolution_scale, 0.5f);
  EXPECT_EQ(back->bounces, 16);
  for (const float bad_scale : {-0.25f, 1.5f, NAN}) {
    v1::BakeSettings bad;
    bad.set_indirect_resolution_scale(bad_scale);
    EXPECT_THAT(std::string(FromProto(bad).status().message()),
                HasSubstr("field indirect_resolution_scale"))
        << bad_scale;
  }
}

}  // namespace
}  // namespace cloudgi
