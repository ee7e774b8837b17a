// The CPU gather against analytic answers (furnace, sky, occluder, disk form factor, leaks)
// and the brute-force Monte Carlo gather.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <utility>

#include "gather_test_util.h"
#include "server/bake/octree/gather_internal.h"

namespace cloudgi {
namespace {

constexpr float kPi = std::numbers::pi_v<float>;
// The disk test's cut: nodes well below the disk's size, so their disks' spill over its rim
// (disk_factor > 1) stays small ("d >> cut").
constexpr float kDiskSolidAngle = 0.002f;

std::vector<glm::vec3> Gather(const std::vector<Surfel>& surfels,
                              const std::vector<Receiver>& receivers, const GatherOptions& o) {
  absl::StatusOr<Octree> tree = BuildOctreeCpu(surfels, BoundsOf(surfels, receivers));
  EXPECT_TRUE(tree.ok()) << tree.status();
  absl::StatusOr<std::vector<glm::vec3>> e = GatherIrradianceCpu(*tree, surfels, receivers, o);
  EXPECT_TRUE(e.ok()) << e.status();
  return e.ok() ? *e : std::vector<glm::vec3>(receivers.size(), glm::vec3(-1.0f));
}

// Form factor from a point to the rectangle [0, a] × [0, b] at height h, corner above it.
double CornerFactor(double a, double b, double h) {
  const double x = a / h, y = b / h;
  return (x / std::sqrt(1 + x * x) * std::atan(y / std::sqrt(1 + x * x)) +
          y / std::sqrt(1 + y * y) * std::atan(x / std::sqrt(1 + y * y))) /
         (2.0 * std::numbers::pi);
}

TEST(GatherCpuTest, FurnaceRoomSeesItsRadiosity) {
  const glm::vec3 b(1.0f, 0.5f, 0.25f);
  const std::vector<Surfel> room = BoxRoom(glm::vec3(0.0f), 2.0f, 16, b);
  std::vector<Receiver> rx = RandomReceivers(40, glm::vec3(0.3f), glm::vec3(1.7f), 7);
  for (const Receiver& r : SurfelReceivers(room, 29)) rx.push_back(r);
  GatherOptions o;
  o.sky_radiance = glm::vec3(100.0f);  // a hole would show at once
  const std::vector<glm::vec3> e = Gather(room, rx, o);
  for (size_t i = 0; i < rx.size(); ++i) {
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(e[i][c], b[c], 0.02f * b[c]) << "receiver " << i;
  }
}

TEST(GatherCpuTest, SealedBoxLeaksNoSky) {
  const std::vector<Surfel> room = BoxRoom(glm::vec3(-1.0f), 2.0f, 16, glm::vec3(0.0f));
  std::vector<Receiver> rx = RandomReceivers(40, glm::vec3(-0.9f), glm::vec3(0.9f), 11);
  for (const Receiver& r : SurfelReceivers(room, 17)) rx.push_back(r);
  GatherOptions o;
  o.sky_radiance = glm::vec3(1000.0f);
  const std::vector<glm::vec3> e = Gather(room, rx, o);
  for (size_t i = 0; i < rx.size(); ++i) {
    EXPECT_LE(e[i].x, 1e-3f * kPi * 1000.0f) << "receiver " << i;
  }
}

TEST(GatherCpuTest, LoneReceiverSeesTheSky) {
  GatherOptions o;
  o.sky_radiance = glm::vec3(2.0f, 3.0f, 5.0f);
  const std::vector<Receiver> rx = {{glm::vec3(0.0f), glm::normalize(glm::vec3(1, 2, 3))}};
  const std::vector<glm::vec3> e = Gather({}, rx, o);
  EXPECT_NEAR(e[0].x, kPi * 2.0f, 1e-5f);
  EXPECT_NEAR(e[0].z, kPi * 5.0f, 1e-5f);
  // A bright quad entirely below the receiver's tangent plane changes nothing.
  std::vector<Surfel> below;
  AddQuad(&below, glm::vec3(0, 0, -1), glm::vec3(4, 0, 0), glm::vec3(0, 4, 0), glm::vec3(0, 0, 1),
          8, glm::vec3(50.0f));
  const std::vector<Receiver> up = {{glm::vec3(0.0f), glm::vec3(0, 0, 1)}};
  EXPECT_NEAR(Gather(below, up, o)[0].y, kPi * 3.0f, 1e-5f);
}

TEST(GatherCpuTest, LargeOccluderBlocksTheSky) {
  // A 40 m square at 1 m above the receiver, facing down: it covers all but ~1 % of the
  // cosine-weighted hemisphere (form factor from four corner rectangles).
  std::vector<Surfel> quad;
  AddQuad(&quad, glm::vec3(0, 0, 1), glm::vec3(40, 0, 0), glm::vec3(0, 40, 0), glm::vec3(0, 0, -1),
          128, glm::vec3(2.0f));
  const double f = 4.0 * CornerFactor(20, 20, 1);
  const std::vector<Receiver> rx = {{glm::vec3(0.0f), glm::vec3(0, 0, 1)},
                                    {glm::vec3(0.1f, -0.2f, 0.0f), glm::vec3(0, 0, 1)}};
  GatherOptions sky_only;
  sky_only.sky_radiance = glm::vec3(1.0f);
  std::vector<Surfel> black = quad;
  for (Surfel& s : black) s.radiosity = glm::vec3(0.0f);
  const std::vector<glm::vec3> occluded = Gather(black, rx, sky_only);
  const std::vector<glm::vec3> lit = Gather(quad, rx, GatherOptions{});
  for (size_t i = 0; i < rx.size(); ++i) {
    EXPECT_LE(occluded[i].x, 0.01f * kPi) << "receiver " << i;
    EXPECT_NEAR(occluded[i].x, kPi * (1.0 - f), 0.005 * kPi) << "receiver " << i;
    EXPECT_NEAR(lit[i].x, 2.0 * f, 0.02 * 2.0 * f) << "receiver " << i;
  }
}

TEST(GatherCpuTest, DiskFormFactor) {
  // A disk of radius r at distance d on the receiver's axis: E = B r² / (r² + d²).
  for (const float d : {2.0f, 4.0f}) {
    float area = 0.0f;
    const std::vector<Surfel> disk = DiskOfSurfels(1.0f, d, 0.02f, glm::vec3(3.0f), &area);
    const float r2 = area / kPi;  // the radius of the surfels' actual area
    // One receiver per jitter pattern: their mean is the 16-pattern estimate.
    const std::vector<Receiver> rx(16, Receiver{glm::vec3(0.0f), glm::vec3(0, 0, 1)});
    GatherOptions o;
    o.resolution = 32;
    o.jitter = true;
    o.max_solid_angle = kDiskSolidAngle;
    const float want = 3.0f * r2 / (r2 + d * d);
    float mean = 0.0f;
    for (const glm::vec3& e : Gather(disk, rx, o)) mean += e.x / float(rx.size());
    EXPECT_NEAR(mean, want, 0.05f * want) << "d = " << d;
  }
}

TEST(GatherCpuTest, MatchesMonteCarloInAColouredRoom) {
  // Walls of different radiosity and a floating occluder: the cut, the SH disks and the
  // micro-buffer against brute-force rays through every surfel disk.
  std::vector<Surfel> s = BoxRoom(glm::vec3(0.0f), 2.0f, 12, glm::vec3(0.2f));
  for (size_t i = 0; i < s.size(); ++i) {
    s[i].radiosity = glm::vec3(0.5f + s[i].normal.x, 1.0f + 0.5f * s[i].normal.y, 0.3f);
  }
  AddQuad(&s, glm::vec3(1.0f, 1.2f, 1.0f), glm::vec3(0.8f, 0, 0), glm::vec3(0, 0, 0.8f),
          glm::vec3(0, -1, 0), 8, glm::vec3(4.0f, 0.0f, 0.0f));
  const std::vector<Receiver> rx = SurfelReceivers(s, 41);
  GatherOptions o;
  const std::vector<glm::vec3> got = Gather(s, rx, o);
  absl::StatusOr<std::vector<glm::vec3>> mc = GatherIrradianceMonteCarlo(s, rx, o, 4096, 1);
  ASSERT_TRUE(mc.ok()) << mc.status();
  double err2 = 0.0, ref2 = 0.0;
  for (size_t i = 0; i < rx.size(); ++i) {
    const glm::vec3 d = got[i] - (*mc)[i];
    err2 += glm::dot(d, d);
    ref2 += glm::dot((*mc)[i], (*mc)[i]);
  }
  std::printf("relative RMS error vs Monte Carlo: %.4f\n", std::sqrt(err2 / ref2));
  EXPECT_LT(std::sqrt(err2 / ref2), 0.05) << "relative RMS error over " << rx.size();
}

// Closed boxes ("buildings", outward normals, each face its own colour) on a ground square, at
// 30–70 m from receivers near the origin: the distant clutter GatherOptions::far_distance lets
// aggregate whichever way its nodes face.
// The cut's rule alone: occlusion culling off (OcclusionCullingKeepsEveryCellsNearestHit).
size_t CutSize(const std::vector<Surfel>& surfels, const Receiver& r, GatherOptions o) {
  o.occlusion_cull = false;
  absl::StatusOr<Octree> tree = BuildOctreeCpu(surfels, BoundsOf(surfels, {r}));
  EXPECT_TRUE(tree.ok()) << tree.status();
  absl::StatusOr<gather::Setup> setup = gather::MakeSetup(*tree, surfels, {r}, o);
  EXPECT_TRUE(setup.ok()) << setup.status();
  std::vector<gather::Element> cut;
  std::vector<Surfel> storage;
  gather::CollectCut(*setup, gather::SortedSurfels(*tree, surfels, &storage),
                     gather::MakeFrame(r, 0, *setup), &cut);
  return cut.size();
}

TEST(GatherCpuTest, FarDistanceCutsLessAndStillMatchesMonteCarloInAStreet) {
  const std::vector<Surfel> s = Street();
  std::vector<Receiver> rx;
  for (int i = 0; i < 12; ++i) {
    const float a = 0.5f * float(i);
    rx.push_back({glm::vec3(4.0f * std::cos(a), 0.0f, 4.0f * std::sin(a)), glm::vec3(0, 1, 0)});
  }
  rx.push_back({glm::vec3(0, 2, 0), glm::vec3(1, 0, 0)});
  rx.push_back({glm::vec3(0, 2, 0), glm::normalize(glm::vec3(-1, 1, 1))});
  GatherOptions o;
  o.sky_radiance = glm::vec3(1.0f);
  o.max_solid_angle = 0.1f;  // as the bake
  GatherOptions far = o;
  far.far_distance = 32.0f;
  // As the bake: beyond far_distance, nodes low over the receivers' horizon count by their
  // cosine-weighted solid angle.
  GatherOptions grazing = far;
  grazing.min_cosine = 0.25f;
  absl::StatusOr<std::vector<glm::vec3>> mc = GatherIrradianceMonteCarlo(s, rx, o, 2048, 3);
  ASSERT_TRUE(mc.ok()) << mc.status();
  for (const GatherOptions& opt : {o, far, grazing}) {
    const std::vector<glm::vec3> got = Gather(s, rx, opt);
    double err2 = 0.0, ref2 = 0.0, sum = 0.0, ref = 0.0;
    for (size_t i = 0; i < rx.size(); ++i) {
      const glm::vec3 d = got[i] - (*mc)[i];
      err2 += glm::dot(d, d), ref2 += glm::dot((*mc)[i], (*mc)[i]);
      sum += got[i].x + got[i].y + got[i].z, ref += (*mc)[i].x + (*mc)[i].y + (*mc)[i].z;
    }
    std::printf(
        "far_distance %.0f m, min_cosine %.2f: relative RMS error vs Monte Carlo %.4f, mean "
        "%.4f\n",
        opt.far_distance, opt.min_cosine, std::sqrt(err2 / ref2), sum / ref);
    EXPECT_LT(std::sqrt(err2 / ref2), 0.03)
        << "far_distance " << opt.far_distance << ", min_cosine " << opt.min_cosine;
    EXPECT_NEAR(sum / ref, 1.0, 0.01)
        << "far_distance " << opt.far_distance << ", min_cosine " << opt.min_cosine;
  }
  size_t strict = 0, relaxed = 0, weighted = 0;
  for (const Receiver& r : rx) {
    strict += CutSize(s, r, o), relaxed += CutSize(s, r, far), weighted += CutSize(s, r, grazing);
  }
  std::printf("cut: %zu disks per receiver, %zu with far_distance, %zu with min_cosine too\n",
              strict / rx.size(), relaxed / rx.size(), weighted / rx.size());
  EXPECT_LT(relaxed * 10, strict * 8);    // at least 20 % fewer
  EXPECT_LT(weighted * 10, relaxed * 8);  // at least 20 % fewer again
}

// A gather for a few receivers keeps, of the tree, only what their cuts can reach, and gives
// them the same E to the bit: the street seen from a corner of it, and from its middle.
TEST(GatherCpuTest, PruningForTheReceiversKeepsTheirCutsAndDropsTheRest) {
  const std::vector<Surfel> s = Street();
  std::vector<std::vector<Receiver>> sets = {StreetCornerReceivers(), {}};
  for (int i = 0; i < 40; ++i) {
    const float a = 0.37f * float(i);
    sets[1].push_back(
        {glm::vec3(4.0f * std::cos(a), 0.0f, 4.0f * std::sin(a)), glm::vec3(0, 1, 0)});
  }
  GatherOptions plain;  // the default cut (0.03 sr), no far distance
  plain.sky_radiance = glm::vec3(1.0f);
  const GatherOptions bake = BakeLikeStreetOptions();
  for (const std::vector<Receiver>& rx : sets) {
    for (const GatherOptions& o : {plain, bake}) {
      absl::StatusOr<Octree> tree = BuildOctreeCpu(s, BoundsOf(s, rx));
      ASSERT_TRUE(tree.ok()) << tree.status();
      std::vector<float> back, pruned_back;
      absl::StatusOr<std::vector<glm::vec3>> e = GatherIrradianceCpu(*tree, s, rx, o, &back);
      ASSERT_TRUE(e.ok()) << e.status();
      std::vector<Surfel> sources = s;
      SortSurfelsLikeTree(&*tree, &sources);
      GatherOptions cut = o;
      const PruneStats stats = PruneForReceivers(&*tree, &sources, rx, &cut);
      std::printf(
          "max_solid_angle %.2f, receivers at (%.0f, %.0f): %zu of %zu nodes, %zu of %zu "
          "surfels\n",
          o.max_solid_angle, rx[0].position.x, rx[0].position.z, stats.nodes_after,
          stats.nodes_before, stats.surfels_after, stats.surfels_before);
      EXPECT_EQ(stats.nodes_after, tree->nodes.size());
      EXPECT_EQ(stats.surfels_after, sources.size());
      EXPECT_LT(stats.nodes_after * 2, stats.nodes_before);
      EXPECT_LT(stats.surfels_after * 2, stats.surfels_before);
      absl::StatusOr<std::vector<glm::vec3>> got =
          GatherIrradianceCpu(*tree, sources, rx, cut, &pruned_back);
      ASSERT_TRUE(got.ok()) << got.status();
      for (size_t i = 0; i < rx.size(); ++i) {
        EXPECT_EQ((*got)[i], (*e)[i]) << "receiver " << i;
        EXPECT_EQ(pruned_back[i], back[i]) << "receiver " << i;
      }
    }
  }
}

// Per cell, the nearest hit's radiance (sky where none) of each receiver's cut.
std::vector<glm::vec3> CellRadiance(const std::vector<Surfel>& surfels,
                                    const std::vector<Receiver>& rx, const GatherOptions& o,
                                    size_t* elements) {
  absl::StatusOr<Octree> tree = BuildOctreeCpu(surfels, BoundsOf(surfels, rx));
  EXPECT_TRUE(tree.ok()) << tree.status();
  absl::StatusOr<gather::Setup> setup = gather::MakeSetup(*tree, surfels, rx, o);
  EXPECT_TRUE(setup.ok()) << setup.status();
  std::vector<Surfel> storage;
  const std::vector<Surfel>& sorted = gather::SortedSurfels(*tree, surfels, &storage);
  std::vector<glm::vec3> out;
  std::vector<gather::Element> cut;
  *elements = 0;
  for (size_t r = 0; r < rx.size(); ++r) {
    const gather::Frame f = gather::MakeFrame(rx[r], uint32_t(r), *setup);
    cut.clear();
    gather::CollectCut(*setup, sorted, f, &cut);
    *elements += cut.size();
    for (int c = 0; c < setup->cells; ++c) {
      const glm::vec4& d = setup->dirs[size_t(f.pattern) * setup->cells + size_t(c)];
      const glm::vec3 w = f.tangent * d.x + f.bitangent * d.y + f.normal * d.z;
      float depth = std::numeric_limits<float>::infinity();
      glm::vec3 radiance = o.sky_radiance;
      for (const gather::Element& e : cut) gather::TestDisk(w, e, &depth, &radiance);
      out.push_back(radiance);
    }
  }
  return out;
}

TEST(GatherCpuTest, OcclusionCullingKeepsEveryCellsNearestHit) {
  std::vector<Surfel> room = BoxRoom(glm::vec3(0.0f), 2.0f, 12, glm::vec3(0.2f));
  for (size_t i = 0; i < room.size(); ++i) {
    room[i].radiosity =
        glm::vec3(0.5f + room[i].normal.x, 1.0f + 0.5f * room[i].normal.y, float(i % 7));
  }
  AddQuad(&room, glm::vec3(1.0f, 1.2f, 1.0f), glm::vec3(0.8f, 0, 0), glm::vec3(0, 0, 0.8f),
          glm::vec3(0, -1, 0), 8, glm::vec3(4.0f, 0.0f, 0.0f));
  const std::vector<Surfel> street = Street();
  std::vector<Receiver> street_rx = SurfelReceivers(street, 97);
  for (int i = 0; i < 12; ++i) {
    const float a = 0.5f * float(i);
    street_rx.push_back(
        {glm::vec3(4.0f * std::cos(a), 0.0f, 4.0f * std::sin(a)), glm::vec3(0, 1, 0)});
  }
  struct Case {
    const char* name;
    const std::vector<Surfel>& surfels;
    std::vector<Receiver> rx;
  };
  for (const Case& k :
       {Case{"room", room, SurfelReceivers(room, 7)}, Case{"street", street, street_rx}}) {
    for (const auto& [jitter, resolution] :
         {std::pair{false, 16}, std::pair{true, 16}, std::pair{false, 8}, std::pair{true, 32}}) {
      GatherOptions all;
      all.sky_radiance = glm::vec3(3.0f);
      all.max_solid_angle = 0.1f;
      all.far_distance = 32.0f;
      all.min_cosine = 0.25f;
      all.jitter = jitter;
      all.resolution = resolution;
      all.occlusion_cull = false;
      GatherOptions culled = all;
      culled.occlusion_cull = true;
      size_t n_all = 0, n_culled = 0;
      const std::vector<glm::vec3> a = CellRadiance(k.surfels, k.rx, all, &n_all);
      const std::vector<glm::vec3> b = CellRadiance(k.surfels, k.rx, culled, &n_culled);
      size_t differ = 0;
      for (size_t c = 0; c < a.size(); ++c) differ += a[c] != b[c];
      std::printf(
          "%s at %d²%s: %zu of %zu cells differ; cut %zu disks per receiver, %zu with occlusion "
          "culling\n",
          k.name, resolution, jitter ? " (jitter)" : "", differ, a.size(), n_all / k.rx.size(),
          n_culled / k.rx.size());
      EXPECT_EQ(differ, 0u) << k.name << " at " << resolution;
    }
  }
}

TEST(GatherCpuTest, FarDistanceLeaksNoMoreSkyIntoALargeHall) {
  // Black walls 96 m apart, receivers ~40 m from every wall: the walls' edges and corners are
  // mixed-normal nodes seen from inside (an open shell's side), which far_distance lets
  // aggregate. The strict cut's disks leave ~0.4 % of the sky through here already.
  const std::vector<Surfel> hall = BoxRoom(glm::vec3(0.0f), 96.0f, 48, glm::vec3(0.0f));
  const std::vector<Receiver> rx = RandomReceivers(40, glm::vec3(40.0f), glm::vec3(56.0f), 5);
  GatherOptions o;
  o.sky_radiance = glm::vec3(1000.0f);
  o.max_solid_angle = 0.1f;
  GatherOptions far = o;
  far.far_distance = 32.0f;
  GatherOptions grazing = far;  // as the bake
  grazing.min_cosine = 0.25f;
  const std::vector<glm::vec3> strict = Gather(hall, rx, o);
  const float sky = kPi * 1000.0f;
  // Leaks are single cells of the 16 × 16 micro-buffer (1/256 of the sky each) through gaps
  // between disks; count them.
  const float cell = sky / 256.0f;
  int leaks_strict = 0;
  for (const glm::vec3& e : strict) leaks_strict += int(std::lround(e.x / cell));
  for (const GatherOptions& opt : {far, grazing}) {
    const std::vector<glm::vec3> relaxed = Gather(hall, rx, opt);
    int leaks = 0, worst = 0;
    for (const glm::vec3& e : relaxed) {
      const int n = int(std::lround(e.x / cell));
      leaks += n, worst = std::max(worst, n);
    }
    std::printf(
        "sky cells leaked over %zu receivers: %d, %d with far_distance, min_cosine %.2f (at most "
        "%d in one)\n",
        rx.size(), leaks_strict, leaks, opt.min_cosine, worst);
    EXPECT_LE(worst, 1) << "min_cosine " << opt.min_cosine;
    EXPECT_LE(leaks, leaks_strict + 2) << "min_cosine " << opt.min_cosine;
  }
}

TEST(GatherCpuTest, BadInputNamesTheItem) {
  const std::vector<Surfel> room = BoxRoom(glm::vec3(0.0f), 2.0f, 4, glm::vec3(1.0f));
  absl::StatusOr<Octree> tree = BuildOctreeCpu(room, BoundsOf(room, {}));
  ASSERT_TRUE(tree.ok());
  std::vector<Receiver> rx = {{glm::vec3(1.0f), glm::vec3(0, 0, 1)},
                              {glm::vec3(1.0f), glm::vec3(0, 0, 2)}};
  absl::StatusOr<std::vector<glm::vec3>> e = GatherIrradianceCpu(*tree, room, rx, {});
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.status().message().find("receiver 1"), std::string::npos) << e.status();
  GatherOptions o;
  o.resolution = 12;
  e = GatherIrradianceCpu(*tree, room, {rx[0]}, o);
  EXPECT_NE(e.status().message().find("resolution"), std::string::npos) << e.status();
  o = GatherOptions{};
  o.far_distance = -1.0f;
  e = GatherIrradianceCpu(*tree, room, {rx[0]}, o);
  EXPECT_NE(e.status().message().find("far_distance"), std::string::npos) << e.status();
  o = GatherOptions{};
  o.min_cosine = 0.0f;
  e = GatherIrradianceCpu(*tree, room, {rx[0]}, o);
  EXPECT_NE(e.status().message().find("min_cosine"), std::string::npos) << e.status();
  std::vector<Surfel> fewer(room.begin(), room.end() - 1);
  e = GatherIrradianceCpu(*tree, fewer, {rx[0]}, {});
  EXPECT_EQ(e.status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace cloudgi
