// Morton keys, input validation and the CPU reference octree.
#include <gtest/gtest.h>

#include <cstring>

#include "octree_test_util.h"

namespace cloudgi {
namespace {

const Bounds kUnitBox{glm::vec3(0.0f), glm::vec3(2.0f, 1.0f, 0.5f)};

TEST(MortonTest, KnownCodes) {
  EXPECT_EQ(MortonEncode(1, 0, 0), 1u);
  EXPECT_EQ(MortonEncode(0, 1, 0), 2u);
  EXPECT_EQ(MortonEncode(0, 0, 1), 4u);
  EXPECT_EQ(MortonEncode(3, 5, 6), 0b110101011u);
  EXPECT_EQ(MortonEncode(1023, 1023, 1023), 0x3fffffffu);
  EXPECT_EQ(MortonEncode(512, 0, 0), 1u << 27);
}

TEST(MortonTest, KeysOverCubicCells) {
  // Largest side 2 m: cells of 2/1024 m on every axis, anchored at lo.
  EXPECT_EQ(MortonKeyOf(glm::vec3(0.0f), kUnitBox), 0u);
  EXPECT_EQ(MortonKeyOf(glm::vec3(1.0f, 0.0f, 0.0f), kUnitBox), 1u << 27);   // x cell 512
  EXPECT_EQ(MortonKeyOf(glm::vec3(0.0f, 0.5f, 0.0f), kUnitBox), 2u << 24);   // y cell 256
  EXPECT_EQ(MortonKeyOf(glm::vec3(0.0f, 0.0f, 0.25f), kUnitBox), 4u << 21);  // z cell 128
  EXPECT_EQ(MortonKeyOf(glm::vec3(2.0f, 0.0f, 0.0f), kUnitBox), MortonEncode(1023, 0, 0));
  EXPECT_EQ(MortonKeyOf(glm::vec3(3.0f / 1024.0f, 0.0f, 0.0f), kUnitBox), MortonEncode(1, 0, 0));
}

TEST(OctreeValidateTest, NamesTheBadSurfel) {
  std::vector<Surfel> s = RandomSurfels(5, kUnitBox, 1);
  s[3].position.x = NAN;
  absl::StatusOr<Octree> t = BuildOctreeCpu(s, kUnitBox);
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.status().message().find("surfel 3"), std::string::npos) << t.status();

  s = RandomSurfels(5, kUnitBox, 1);
  s[2].position = glm::vec3(5.0f);
  t = BuildOctreeCpu(s, kUnitBox);
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.status().message().find("surfel 2: position"), std::string::npos) << t.status();

  s = RandomSurfels(5, kUnitBox, 1);
  s[1].area = -1.0f;
  EXPECT_NE(BuildOctreeCpu(s, kUnitBox).status().message().find("surfel 1: negative area"),
            std::string::npos);
  s = RandomSurfels(5, kUnitBox, 1);
  s[4].normal = glm::vec3(2.0f, 0.0f, 0.0f);
  EXPECT_NE(BuildOctreeCpu(s, kUnitBox).status().message().find("surfel 4: normal"),
            std::string::npos);
  const Bounds inverted{glm::vec3(1.0f), glm::vec3(0.0f)};
  EXPECT_EQ(BuildOctreeCpu({}, inverted).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(OctreeCpuTest, EmptyInputGivesEmptyTree) {
  absl::StatusOr<Octree> t = BuildOctreeCpu({}, kUnitBox);
  ASSERT_TRUE(t.ok()) << t.status();
  ExpectWellFormed(*t, {});
}

TEST(OctreeCpuTest, WellFormedAndRootSumsAllSurfels) {
  const std::vector<Surfel> s = RandomSurfels(20000, kUnitBox, 7, 50);
  absl::StatusOr<Octree> t = BuildOctreeCpu(s, kUnitBox);
  ASSERT_TRUE(t.ok()) << t.status();
  ExpectWellFormed(*t, s);
  std::array<double, kShCoeffs> area{};
  std::array<double, 3 * kShCoeffs> power{};
  glm::dvec3 wpos(0.0);
  double total = 0.0;
  for (const Surfel& x : s) {
    std::array<float, kShCoeffs> a;
    std::array<float, 3 * kShCoeffs> p;
    SurfelSh(x.normal, x.area, x.radiosity, &a, &p);
    for (int k = 0; k < kShCoeffs; ++k) area[k] += a[k];
    for (int k = 0; k < 3 * kShCoeffs; ++k) power[k] += p[k];
    wpos += double(x.area) * glm::dvec3(x.position);
    total += x.area;
  }
  const OctreeNode& root = t->nodes[0];
  const NodeSh root_sh = t->ShOf(0, s);
  // Float sums of 20k terms: relative error ~1e-5 of the magnitudes summed (area·2π, power·B·π).
  for (int k = 0; k < kShCoeffs; ++k) EXPECT_NEAR(root_sh.area[k], area[k], 1e-4 * total * 6.3);
  for (int k = 0; k < 3 * kShCoeffs; ++k) {
    EXPECT_NEAR(root_sh.power[k], power[k], 1e-4 * total * 31.5);
  }
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(root.mean_position[a], wpos[a] / total, 1e-4);
  EXPECT_GT(t->nodes.size(), s.size() / 2);  // most random surfels get their own leaf
}

// Reordered into the tree's order, the surfels give the tree built from them: the same nodes
// bit for bit and the identity order.
TEST(OctreeCpuTest, SurfelsSortedLikeTheTreeBuildTheSameTree) {
  const std::vector<Surfel> s = RandomSurfels(5000, kUnitBox, 11, 7);
  absl::StatusOr<Octree> t = BuildOctreeCpu(s, kUnitBox);
  ASSERT_TRUE(t.ok()) << t.status();
  const std::vector<uint32_t> order = t->surfel_order;
  std::vector<Surfel> sorted = s;
  SortSurfelsLikeTree(&*t, &sorted);
  for (size_t i = 0; i < s.size(); ++i) {
    ASSERT_EQ(t->surfel_order[i], i);
    ASSERT_EQ(std::memcmp(&sorted[i], &s[order[i]], sizeof(Surfel)), 0) << "surfel " << i;
  }
  absl::StatusOr<Octree> again = BuildOctreeCpu(sorted, kUnitBox);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->surfel_order, t->surfel_order);
  EXPECT_EQ(again->surfel_keys, t->surfel_keys);
  ASSERT_EQ(again->nodes.size(), t->nodes.size());
  for (size_t j = 0; j < t->nodes.size(); ++j) {
    ASSERT_EQ(std::memcmp(&again->nodes[j], &t->nodes[j], sizeof(OctreeNode)), 0) << "node " << j;
  }
  ASSERT_EQ(again->sh.size(), t->sh.size());
  for (size_t j = 0; j < t->sh.size(); ++j) {
    ASSERT_EQ(std::memcmp(&again->sh[j], &t->sh[j], sizeof(NodeSh)), 0) << "SH " << j;
  }
}

}  // namespace
}  // namespace cloudgi
