#include "client/minpatch.h"

#include <gtest/gtest.h>

namespace cloudgi {
namespace {

TEST(DiffBakesTest, AddedChangedRemovedWithBakeFileNames) {
  const PatchDelta d = DiffBakes({{"Floor", "f1"}, {"Root/Box", "b1"}, {"Gone", "g1"}},
                                 {{"Floor", "f1"}, {"Root/Box", "b2"}, {"New", "n1"}});
  ASSERT_EQ(d.added.size(), 1u);
  EXPECT_EQ(d.added[0].model_id, "New");
  EXPECT_EQ(d.added[0].file, "lightmaps/New.exr");
  EXPECT_EQ(d.added[0].digest, "n1");
  ASSERT_EQ(d.changed.size(), 1u);
  EXPECT_EQ(d.changed[0].model_id, "Root/Box");
  EXPECT_EQ(d.changed[0].file, "lightmaps/Root__Box.exr") << "named as cloudgi bake names it";
  EXPECT_EQ(d.changed[0].from_digest, "b1");
  EXPECT_EQ(d.changed[0].to_digest, "b2");
  ASSERT_EQ(d.removed.size(), 1u);
  EXPECT_EQ(d.removed[0].model_id, "Gone");
  EXPECT_EQ(d.removed[0].digest, "g1");
  EXPECT_FALSE(d.empty());
}

TEST(DiffBakesTest, SameBakeIsEmpty) {
  const std::map<std::string, std::string> bake = {{"A", "1"}, {"B", "2"}};
  EXPECT_TRUE(DiffBakes(bake, bake).empty());
  EXPECT_TRUE(DiffBakes({}, {}).empty());
}

// Case-insensitive clashes get the same "~2" suffixes as the bake's own files.
TEST(DiffBakesTest, FileNamesFollowTheToRevisionsStems) {
  const PatchDelta d = DiffBakes({}, {{"box", "1"}, {"Box", "2"}});
  ASSERT_EQ(d.added.size(), 2u);
  EXPECT_EQ(d.added[0].model_id, "Box");
  EXPECT_EQ(d.added[0].file, "lightmaps/Box.exr");
  EXPECT_EQ(d.added[1].file, "lightmaps/box~2.exr");
}

}  // namespace
}  // namespace cloudgi
