// CPU-only baker tests: lightmap size rule, UV bounds warnings, light culling, input
// validation (which runs before any Vulkan work) and device choice.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <glm/gtc/matrix_transform.hpp>

#include "server/bake/bake.h"
#include "server/bake/chunks.h"
#include "server/bake/incremental.h"
#include "server/bake/lights.h"
#include "server/bake/tile_digest.h"
#include "server/bake/tiles.h"
#include "server/bake/uv_analysis.h"
#include "server/gpu/context.h"
#include "tests/bake/test_scenes.h"

namespace cloudgi {
namespace {

using testing::AddLight;
using testing::AddModel;
using ::testing::HasSubstr;
using testing::Quad;

TEST(LightmapSizeTest, ResolutionOverrideWins) {
  BakeSettings s;
  s.resolution = 50;
  Model m;
  m.lightmap_size = 64;
  EXPECT_EQ(LightmapSizeFor(m, Quad(10), s), 50);
}

TEST(LightmapSizeTest, PerModelSizeOverride) {
  Model m;
  m.lightmap_size = 64;
  EXPECT_EQ(LightmapSizeFor(m, Quad(10), BakeSettings{}), 64);
}

TEST(LightmapSizeTest, DensityRule) {
  Model m;
  BakeSettings s;  // 16 texels/m
  // 10 m x 10 m, full UV square: sqrt(100 / 1) * 16 = 160.
  EXPECT_EQ(LightmapSizeFor(m, Quad(10), s), 160);
  // A quarter of the UV square: sqrt(100 / 0.25) * 16 = 320, so the island still gets 160^2.
  EXPECT_EQ(LightmapSizeFor(m, Quad(10, 0.0f, 0.5f), s), 320);
  // The world transform counts: scale 2 doubles the side.
  m.world = glm::scale(glm::mat4(1.0f), glm::vec3(2, 1, 2));
  EXPECT_EQ(LightmapSizeFor(m, Quad(10), s), 320);
}

TEST(LightmapSizeTest, PerModelDensityAndMultipleOfFour) {
  Model m;
  m.texel_density = 5;  // 10 m * 5 = 50 -> 52
  EXPECT_EQ(LightmapSizeFor(m, Quad(10), BakeSettings{}), 52);
  BakeSettings s;
  s.min_size = 4;
  s.texel_density = 21;  // 1 m * 21 -> 24
  EXPECT_EQ(LightmapSizeFor(Model{}, Quad(1), s), 24);
}

TEST(LightmapSizeTest, Clamps) {
  BakeSettings s;
  EXPECT_EQ(LightmapSizeFor(Model{}, Quad(0.01f), s), BakeSettings::kDefaultMinSize);
  EXPECT_EQ(LightmapSizeFor(Model{}, Quad(1000), s), BakeSettings::kDefaultMaxSize);
  s.max_size = 100;
  EXPECT_EQ(LightmapSizeFor(Model{}, Quad(1000), s), 100);
}

TEST(UvOverlapTest, OutsideUnitSquareWarns) {
  Model m;
  m.id = "wall";
  const std::vector<BakeWarning> w = CheckLightmapUvs(m, Quad(1, -0.5f, 0.5f));
  ASSERT_EQ(w.size(), 1u);
  EXPECT_THAT(w[0].message, HasSubstr("outside [0,1]"));
  EXPECT_TRUE(CheckLightmapUvs(m, Quad(1)).empty());
}

TEST(LightsTest, RangeCullsAgainstWorldBounds) {
  BakeInput in;
  Light& near = AddLight(in, "near", LightType::kPoint);
  near.position = {0, 2, 0};
  near.range = 3;
  Light& far = AddLight(in, "far", LightType::kPoint);
  far.position = {0, 10, 0};
  far.range = 3;
  AddLight(in, "sun", LightType::kDirectional);
  const Bounds b = WorldBounds(Quad(2).positions, glm::mat4(1.0f));
  const std::vector<GpuLight> lights = LightsFor(in.scene, b);
  ASSERT_EQ(lights.size(), 2u);  // "far", "near", "sun" in id order; "far" culled
  EXPECT_EQ(lights[0].position_type.w, 0.0f);
  EXPECT_EQ(lights[1].position_type.w, 2.0f);
}

BakeInput OneQuad() {
  BakeInput in;
  AddModel(in, "floor", Quad(4));
  return in;
}

TEST(ValidateTest, MissingMeshNamesModel) {
  BakeInput in = OneQuad();
  in.meshes.clear();
  const auto out = Bake(in, nullptr);
  EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(out.status().message(), HasSubstr("model 'floor'"));
}

TEST(ValidateTest, MissingTexcoord1NamesModelAndMesh) {
  BakeInput in;
  MeshData mesh = Quad(4);
  mesh.uv1.clear();
  AddModel(in, "floor", mesh);
  const auto out = Bake(in, nullptr);
  EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(out.status().message(), HasSubstr("model 'floor'"));
  EXPECT_THAT(out.status().message(), HasSubstr("TEXCOORD_1"));
}

TEST(ValidateTest, UnknownMaterialNamesModel) {
  BakeInput in = OneQuad();
  in.scene.models["floor"].material_ids = {"nope"};
  const auto out = Bake(in, nullptr);
  EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(out.status().message(), HasSubstr("model 'floor'"));
  EXPECT_THAT(out.status().message(), HasSubstr("'nope'"));
}

TEST(ValidateTest, BadLightsAndSettings) {
  BakeInput in = OneQuad();
  Light& l = AddLight(in, "lamp", LightType::kSpot);
  l.intensity = std::nanf("");
  auto out = Bake(in, nullptr);
  EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(out.status().message(), HasSubstr("light 'lamp': intensity"));
  l.intensity = 1;
  l.inner_cone_angle = 1.0f;
  l.outer_cone_angle = 0.5f;
  out = Bake(in, nullptr);
  EXPECT_THAT(out.status().message(), HasSubstr("light 'lamp': cone angles"));
  l.inner_cone_angle = 0.0f;
  Light& sun = AddLight(in, "sun", LightType::kDirectional);
  sun.source_size = 3.2f;  // an angular diameter beyond a hemisphere
  out = Bake(in, nullptr);
  EXPECT_THAT(out.status().message(), HasSubstr("light 'sun': source_size"));
  sun.source_size = 0.0093f;
  in.settings.sun_shadow_cache_bytes = 1000;
  out = Bake(in, nullptr);
  EXPECT_THAT(out.status().message(), HasSubstr("sun_shadow_cache_bytes"));
  in.settings.sun_shadow_cache_bytes = BakeSettings::kDefaultSunShadowCacheBytes;
  in.settings.max_size = 1 << 20;
  out = Bake(in, nullptr);
  EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(out.status().message(), HasSubstr("max_size"));
}

TEST(ValidateTest, MissingTexture) {
  BakeInput in = OneQuad();
  Material& mat = in.scene.materials["red"];
  mat.id = "red";
  mat.base_color_texture = DigestOf("not uploaded");
  mat.base_color_texcoord = 1;
  in.scene.models["floor"].material_ids = {"red"};
  const auto out = Bake(in, nullptr);
  EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(out.status().message(), HasSubstr("material 'red': base_color_texture"));
}

TEST(ChooseDeviceTest, PrefersDiscreteThenOverrides) {
  const std::vector<gpu::DeviceCandidate> devices = {
      {"llvmpipe (LLVM 15)", VK_PHYSICAL_DEVICE_TYPE_CPU, true},
      {"Old GPU", VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU, false},
      {"Intel Iris", VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU, true},
      {"NVIDIA H100", VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU, true}};
  EXPECT_EQ(*gpu::ChooseDevice(devices, ""), 3);
  EXPECT_EQ(*gpu::ChooseDevice(devices, "0"), 0);
  EXPECT_EQ(*gpu::ChooseDevice(devices, "iris"), 2);
  EXPECT_EQ(gpu::ChooseDevice(devices, "7").status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(gpu::ChooseDevice(devices, "amd").status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(gpu::ChooseDevice(devices, "old").status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(gpu::ChooseDevice({devices[1]}, "").status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(gpu::ChooseDevice({}, "").status().code(), absl::StatusCode::kUnavailable);
}

TEST(ChunksTest, CoverTheRasterOnTexelBoundaries) {
  const std::vector<SampleChunk> chunks = SampleChunks(/*samples=*/100, /*factor=*/4, 30);
  ASSERT_EQ(chunks.size(), 16u);  // sides of 28 samples (7 texels): 28, 28, 28, 16
  int64_t area = 0;
  for (const SampleChunk& c : chunks) {
    EXPECT_EQ(c.origin.x % 4, 0);
    EXPECT_EQ(c.origin.y % 4, 0);
    EXPECT_LE(c.size.x, 28);
    area += int64_t{c.size.x} * c.size.y;
  }
  EXPECT_EQ(area, 100 * 100);
  EXPECT_EQ(chunks.back().size, glm::ivec2(16, 16));
  EXPECT_EQ(SampleChunks(8, 4, 1).size(), 4u);  // at least one texel per chunk
}

TEST(ChunksTest, WorldBoundsOfTheChunksPartOfTheMesh) {
  // Quad(10) maps x -> u and z -> v over [0.2, 0.6]: the chunk u, v in [0, 0.25] holds
  // x, z in [-5, -5 + 10 * 0.05 / 0.4].
  const MeshData quad = Quad(10.0f, 0.2f, 0.6f);
  const glm::mat4 up = glm::translate(glm::mat4(1.0f), glm::vec3(0, 3, 0));
  const std::optional<Bounds> b = ChunkWorldBounds(quad, up, {{0, 0}, {25, 25}}, 100);
  ASSERT_TRUE(b.has_value());
  EXPECT_NEAR(b->lo.x, -5.0f, 1e-4f);
  EXPECT_NEAR(b->hi.x, -3.75f, 1e-4f);
  EXPECT_NEAR(b->lo.z, -5.0f, 1e-4f);
  EXPECT_NEAR(b->hi.z, -3.75f, 1e-4f);
  EXPECT_NEAR(b->lo.y, 3.0f, 1e-5f);
  EXPECT_FALSE(ChunkWorldBounds(quad, up, {{75, 75}, {25, 25}}, 100).has_value());  // off the quad
}

Bounds Box(glm::vec3 lo, glm::vec3 hi) { return Bounds{lo, hi}; }

TEST(TilesTest, ModelsBelongToTheTileOfTheirCentreAndMarginsReachNeighbours) {
  const std::vector<Bounds> models = {
      Box({1, 0, 1}, {3, 2, 3}),        // centre (2, 2): tile (0, 0)
      Box({11, 0, 1}, {13, 1, 2}),      // centre (12, 1.5): tile (1, 0), 1 m from tile (0, 0)
      Box({-40, 0, -40}, {40, 0, 40}),  // a ground larger than any tile: centre (0, 0)
      Box({25, 0, 25}, {26, 1, 26}),    // far away: tile (2, 2)
  };
  const std::vector<Tile> tiles = PlanTiles(models, 10.0f, 2.0f);
  ASSERT_EQ(tiles.size(), 3u);  // empty cells are not planned; order: z, then x
  EXPECT_EQ(tiles[0].cell, glm::ivec2(0, 0));
  EXPECT_EQ(tiles[0].owned, (std::vector<size_t>{0, 2}));
  EXPECT_EQ(tiles[0].nearby, (std::vector<size_t>{0, 1, 2}));  // model 1 within the 2 m margin
  EXPECT_EQ(tiles[1].cell, glm::ivec2(1, 0));
  EXPECT_EQ(tiles[1].owned, (std::vector<size_t>{1}));
  EXPECT_EQ(tiles[1].nearby, (std::vector<size_t>{1, 2}));  // model 0 is 7 m away
  EXPECT_EQ(tiles[2].cell, glm::ivec2(2, 2));
  EXPECT_EQ(tiles[2].owned, (std::vector<size_t>{3}));
  EXPECT_EQ(tiles[2].nearby, (std::vector<size_t>{2, 3}));  // the big ground reaches every tile
  // Every model is owned exactly once.
  std::vector<int> owners(models.size(), 0);
  for (const Tile& t : tiles) {
    for (size_t m : t.owned) ++owners[m];
  }
  EXPECT_EQ(owners, (std::vector<int>{1, 1, 1, 1}));
  // Moving the grid's origin moves the cells.
  EXPECT_EQ(PlanTiles(models, 10.0f, 2.0f, {5.0f, 5.0f}).front().cell, glm::ivec2(-1, -1));
}

// The coarse solve's parts: runs of one row's tiles, closed at the count asked or the row's end,
// seeing the union of their tiles' nearby models once each.
TEST(TilesTest, RunsStayInTheirRowAndCloseAtTheCountAsked) {
  std::vector<Tile> tiles(5);
  const glm::ivec2 cells[] = {{0, 0}, {1, 0}, {2, 0}, {0, 1}, {1, 1}};
  const std::vector<std::vector<size_t>> nearby = {{0, 1}, {1, 2}, {2, 3}, {4}, {4, 5}};
  for (size_t t = 0; t < tiles.size(); ++t) tiles[t].cell = cells[t], tiles[t].nearby = nearby[t];
  const std::vector<TileRun> runs = TileRuns(tiles, {3, 3, 3, 1, 1}, 5);
  ASSERT_EQ(runs.size(), 3u);
  EXPECT_EQ(runs[0].first, 0u);  // 3 + 3 reach 5: closed after the second tile
  EXPECT_EQ(runs[0].end, 2u);
  EXPECT_EQ(runs[0].nearby, (std::vector<size_t>{0, 1, 2}));
  EXPECT_EQ(runs[1].first, 2u);  // the row ends under 5
  EXPECT_EQ(runs[1].end, 3u);
  EXPECT_EQ(runs[2].first, 3u);  // a new row starts a new run
  EXPECT_EQ(runs[2].end, 5u);
  EXPECT_EQ(runs[2].nearby, (std::vector<size_t>{4, 5}));
  EXPECT_EQ(TileRuns(tiles, {3, 3, 3, 1, 1}, 1).size(), 5u);  // one tile each
  EXPECT_TRUE(TileRuns({}, {}, 5).empty());
}

// Tiles are named by their inputs: an edit changes the digests of the tiles it can reach and
// no others (issue 5; the minpatch re-bake builds on this).
TEST(TileDigestTest, EditsChangeOnlyTheTilesTheyReach) {
  BakeInput in;
  AddModel(in, "a", Quad(2.0f), glm::translate(glm::mat4(1.0f), {1, 0, 1}));   // tile (0, 0)
  AddModel(in, "b", Quad(2.0f), glm::translate(glm::mat4(1.0f), {41, 0, 1}));  // tile (4, 0)
  Light& lamp = AddLight(in, "lamp", LightType::kPoint);
  lamp.position = {1, 2, 1};
  lamp.range = 5.0f;
  auto digests = [](const BakeInput& input) {
    std::vector<Bounds> bounds;
    for (const auto& [id, m] : input.scene.models) {
      bounds.push_back(WorldBounds(input.meshes.at(m.mesh.hash).positions, m.world));
    }
    const std::vector<Tile> tiles = PlanTiles(bounds, 10.0f, 3.0f);
    std::vector<TileDigests> out;
    for (const Tile& t : tiles) out.push_back(DigestTile(input, bounds, t, 10, 3, 1 << 20, "far"));
    return out;
  };
  const std::vector<TileDigests> base = digests(in);
  ASSERT_EQ(base.size(), 2u);
  EXPECT_NE(base[0].near, base[1].near);
  EXPECT_EQ(digests(in)[0].inputs, base[0].inputs);  // deterministic

  BakeInput moved = in;  // b moves within its tile: tile (0, 0) is untouched
  moved.scene.models["b"].world = glm::translate(glm::mat4(1.0f), {42, 0, 2});
  EXPECT_EQ(digests(moved)[0].near, base[0].near);
  EXPECT_NE(digests(moved)[1].near, base[1].near);

  BakeInput relit = in;  // the lamp reaches a only
  relit.scene.lights["lamp"].color = {1, 0.5f, 0.5f};
  EXPECT_NE(digests(relit)[0].near, base[0].near);
  EXPECT_EQ(digests(relit)[1].near, base[1].near);

  BakeInput denser = in;  // settings reach every tile
  denser.settings.texel_density = 32.0f;
  EXPECT_NE(digests(denser)[1].near, base[1].near);

  // The far field changes every tile's inputs digest but no near digest.
  std::vector<Bounds> bounds;
  for (const auto& [id, m] : in.scene.models) {
    bounds.push_back(WorldBounds(in.meshes.at(m.mesh.hash).positions, m.world));
  }
  const Tile tile = PlanTiles(bounds, 10.0f, 3.0f)[0];
  const TileDigests other = DigestTile(in, bounds, tile, 10, 3, 1 << 20, "another far field");
  EXPECT_EQ(other.near, base[0].near);
  EXPECT_NE(other.inputs, base[0].inputs);
  EXPECT_NE(FarFieldDigest(in, "x"), FarFieldDigest(in, "y"));
}

// --- Incremental bakes (issue 6) ---

RecordedModel OneSurfel(glm::vec3 p, glm::vec3 n, float area, glm::vec3 b, int bounces = 2) {
  RecordedModel m;
  Surfel s;
  s.position = p, s.normal = n, s.area = area, s.albedo = glm::vec3(0.5f);
  m.surfels = {s};
  m.hidden = {0};
  m.radiosity.assign(bounces, {b});
  m.indirect = {glm::vec3(1.0f)};
  m.drift = {0.0f};
  m.bounds = {p - glm::vec3(0.5f), p + glm::vec3(0.5f)};
  return m;
}

TEST(BakeRecordTest, RoundTripsAndRefusesDamage) {
  BakeRecord r;
  r.models["a"] = OneSurfel({1, 2, 3}, {0, 1, 0}, 0.25f, {10, 20, 30});
  r.models["a"].mean_irradiance = 123.5;
  r.models["a"].reuse_bound = 0.002;
  r.models["a"].baked_in = "rev";
  r.models["empty"] = RecordedModel{};
  const std::string bytes = EncodeBakeRecord(r);
  // In pieces (a worker writes it entry by entry as the bake hands them over): the same bytes.
  EXPECT_EQ(EncodeBakeRecordHeader(2) + EncodeBakeRecordEntry("a", r.models["a"]) +
                EncodeBakeRecordEntry("empty", r.models["empty"]),
            bytes);
  absl::StatusOr<BakeRecord> back = DecodeBakeRecord(bytes);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(EncodeBakeRecord(*back), bytes);
  EXPECT_EQ(back->models.at("a").baked_in, "rev");
  EXPECT_EQ(back->models.at("a").radiosity[1][0], glm::vec3(10, 20, 30));
  EXPECT_FALSE(DecodeBakeRecord(bytes.substr(0, bytes.size() - 3)).ok());
  EXPECT_FALSE(DecodeBakeRecord(bytes + "x").ok());
  EXPECT_FALSE(DecodeBakeRecord("not a record").ok());
}

// A surfel that vanishes: its light at a point facing it, d away, is Φ cosθ cosθ' / (π d²) at
// most, and nothing reaches a receiver behind it or one it faces away from.
TEST(ChangeBoundTest, AVanishingSurfelIsBoundedByItsInverseSquareLight) {
  ChangeBound b;
  b.Add({0, 0, 0}, {0, 1, 0}, glm::vec3(100.0f), {0, 0, 0}, {0, 1, 0}, glm::vec3(0.0f));
  const double d = 4.0;
  EXPECT_NEAR(b.AtPoint({0, 4, 0}, {0, -1, 0}), 100.0 / (3.14159265 * d * d), 1e-4);
  EXPECT_EQ(b.AtPoint({0, -4, 0}, {0, 1, 0}), 0.0) << "behind the surfel";
  EXPECT_EQ(b.AtPoint({0, 4, 0}, {0, 1, 0}), 0.0) << "the receiver faces away";
  // 45 degrees off its normal: the source cosine is 1/sqrt(2).
  const float fd = static_cast<float>(d);
  EXPECT_NEAR(b.AtPoint({fd, fd, 0}, glm::vec3(-1, -1, 0) / std::sqrt(2.0f)),
              100.0 * std::sqrt(0.5) / (3.14159265 * 2 * d * d), 1e-4);
  // A flat receiver box level with the surfel sees it at grazing angles only: 0.
  EXPECT_EQ(b.AtBox({{5, 0, -1}, {7, 0, 1}}), 0.0);
  EXPECT_GT(b.AtBox({{5, 0, -1}, {7, 2, 1}}), 0.0);
  EXPECT_TRUE(std::isinf(b.AtPoint({0, 0.0001f, 0}, {0, -1, 0})));
}

// A small move changes the light far away by about 4δ/d of it, capped at old plus new.
TEST(ChangeBoundTest, AMovedSurfelCountsItsMoveNotItsWholeLight) {
  ChangeBound moved, gone;
  moved.Add({0, 0, 0}, {0, 1, 0}, glm::vec3(100.0f), {0.1f, 0, 0}, {0, 1, 0}, glm::vec3(100.0f));
  gone.Add({0, 0, 0}, {0, 1, 0}, glm::vec3(100.0f), {0, 0, 0}, {0, 1, 0}, glm::vec3(0.0f));
  const glm::vec3 p(0, 10, 0), n(0, -1, 0);
  EXPECT_LT(moved.AtPoint(p, n), 0.05 * gone.AtPoint(p, n));
  EXPECT_GT(moved.AtPoint(p, n), 0.0);
  ChangeBound far;  // moved further than the distance: old + new at most
  far.Add({0, 0, 0}, {0, 1, 0}, glm::vec3(100.0f), {0, 20, 0}, {0, 1, 0}, glm::vec3(100.0f));
  EXPECT_LE(far.AtPoint({0, 10, 0.5f}, {0, 0, -1}), 2 * 100.0 / (3.14159265 * 10 * 10) + 1e-6);
}

// A moved shadow lights one patch and darkens another: with visibility unknown in [0, 1] the
// two cannot add, so the bound is the larger of them, per channel, and a colour's shift counts
// the channel that gained or lost the most.
TEST(ChangeBoundTest, GainsAndLossesDoNotAdd) {
  const glm::vec3 up(0, 1, 0), p(0, 10, 0), n(0, -1, 0);
  ChangeBound lit, both;
  lit.Add({1, 0, 0}, up, glm::vec3(0.0f), {1, 0, 0}, up, glm::vec3(100.0f));
  both.Add({1, 0, 0}, up, glm::vec3(0.0f), {1, 0, 0}, up, glm::vec3(100.0f));
  both.Add({-1, 0, 0}, up, glm::vec3(100.0f), {-1, 0, 0}, up, glm::vec3(0.0f));
  EXPECT_NEAR(both.AtPoint(p, n), lit.AtPoint(p, n), 1e-9);
  EXPECT_NEAR(both.AtBox({{-1, 9, -1}, {1, 11, 1}}), lit.AtBox({{-1, 9, -1}, {1, 11, 1}}), 1e-9);
  ChangeBound shift, green;
  shift.Add({0, 0, 0}, up, glm::vec3(100, 0, 0), {0, 0, 0}, up, glm::vec3(0, 60, 0));
  green.Add({0, 0, 0}, up, glm::vec3(0.0f), {0, 0, 0}, up, glm::vec3(100, 0, 0));
  // Red lost 100, green gained 60: 100 (as much as a red surfel of 100 appearing).
  EXPECT_NEAR(shift.AtPoint(p, n), green.AtPoint(p, n), 1e-9);
  EXPECT_NEAR(green.AtPoint(p, n), 100.0 / (3.14159265 * 100), 1e-4);
}

// A surfel moved far, seen from near its new place: the light that came is the change, not
// the old plus the new as a move of either sign would count it.
TEST(ChangeBoundTest, AFarMoveIsTheOldGoneAndTheNewCome) {
  ChangeBound b;
  const glm::vec3 up(0, 1, 0);
  b.Add({0, 0, 0}, up, glm::vec3(100.0f), {20, 0, 0}, up, glm::vec3(100.0f));
  const double come = 100.0 / (3.14159265 * 25);  // 5 m straight above the new place
  const double gone = 100.0 * std::pow(5.0 / std::sqrt(425.0), 2) / (3.14159265 * 425);
  EXPECT_NEAR(b.AtPoint({20, 5, 0}, {0, -1, 0}), std::max(come, gone), 1e-4);
}

// Round 1 on plain boxes: the margin, the sun's shadow volume, a lamp's shadow cone and a changed
// light's range each re-bake what they should and nothing else.
TEST(PlanDirectReachTest, MarginShadowVolumesAndLightRanges) {
  Scene scene;
  std::vector<Bounds> bounds;
  const auto add = [&](const std::string& id, glm::vec3 lo, glm::vec3 hi) {
    scene.models[id].id = id;
    bounds.push_back({lo, hi});  // scene order = id order: ids are added in order
  };
  add("a_moved", {0, 0, 0}, {1, 1, 1});
  add("b_near", {3, 0, 0}, {4, 1, 1});             // 2 m away: within a 3 m margin
  add("c_far", {50, 0, 50}, {51, 1, 51});          // nowhere near anything
  add("d_sun_shadow", {-1, -10, -1}, {2, -9, 2});  // under it, the sun shines straight down
  add("e_lamp_shadow", {20, 0, 0}, {21, 1, 1});    // behind it, seen from the lamp
  add("f_lamp_range", {30, 0, 30}, {31, 1, 31});
  Light sun;
  sun.id = "sun", sun.type = LightType::kDirectional, sun.direction = {0, -1, 0};
  Light lamp;
  lamp.id = "lamp", lamp.range = 40, lamp.position = {-10, 0.5f, 0.5f};
  Light bulb;
  bulb.id = "bulb", bulb.range = 3, bulb.position = {30.5f, 2, 30.5f};
  scene.lights = {{"sun", sun}, {"lamp", lamp}, {"bulb", bulb}};
  BakeBase base;
  base.scene = scene;
  for (size_t i = 0; i < bounds.size(); ++i) {
    const std::string id = std::next(scene.models.begin(), static_cast<long>(i))->first;
    base.record.models[id].bounds = bounds[i];
  }
  base.changes.models = {"a_moved"};
  ReusePlan plan = PlanDirectReach(scene, bounds, base, 3.0f);
  ASSERT_TRUE(plan.full.empty());
  EXPECT_EQ(plan.rebake, (std::vector<bool>{true, true, false, true, true, false}));
  EXPECT_THAT(plan.why[3], ::testing::HasSubstr("sun 'sun'"));
  EXPECT_THAT(plan.why[4], ::testing::HasSubstr("light 'lamp'"));
  base.changes = {{}, {"bulb"}, false};
  plan = PlanDirectReach(scene, bounds, base, 3.0f);
  EXPECT_EQ(plan.rebake, (std::vector<bool>{false, false, false, false, false, true}));
  base.changes = {{}, {"sun"}, false};
  EXPECT_THAT(PlanDirectReach(scene, bounds, base, 3.0f).full, ::testing::HasSubstr("sun"));
  base.changes = {{}, {}, true};
  EXPECT_FALSE(PlanDirectReach(scene, bounds, base, 3.0f).full.empty());
}

}  // namespace
}  // namespace cloudgi
