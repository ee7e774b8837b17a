// The CPU gather against analytic answers (furnace, sky, occluder, disk form factor, leaks)
// and the brute-force Monte Carlo gather.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>

#include "gather_test_util.h"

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
  std::vector<Surfel> fewer(room.begin(), room.end() - 1);
  e = GatherIrradianceCpu(*tree, fewer, {rx[0]}, {});
  EXPECT_EQ(e.status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace cloudgi
