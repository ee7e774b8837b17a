#include "client/file_names.h"

#include <gtest/gtest.h>

#include <set>

#include "absl/strings/ascii.h"

namespace cloudgi {
namespace {

TEST(FileSafeIdTest, KeepsSafeCharacters) {
  EXPECT_EQ(FileSafeId("Floor"), "Floor");
  EXPECT_EQ(FileSafeId("box_1.tall-A"), "box_1.tall-A");
}

TEST(FileSafeIdTest, SlashesBecomeDoubleUnderscores) {
  EXPECT_EQ(FileSafeId("Room/Table/Leg"), "Room__Table__Leg");
  EXPECT_EQ(FileSafeId("/root"), "__root");
}

TEST(FileSafeIdTest, EscapesEverythingElseByteWise) {
  EXPECT_EQ(FileSafeId("a b"), "a%20b");
  EXPECT_EQ(FileSafeId("50%"), "50%25");
  EXPECT_EQ(FileSafeId("a\\b:c"), "a%5Cb%3Ac");
  // UTF-8 "é" (C3 A9) and "箱" (E7 AE B1): every byte escaped, upper-case hex.
  EXPECT_EQ(FileSafeId("caf\xC3\xA9"), "caf%C3%A9");
  EXPECT_EQ(FileSafeId("\xE7\xAE\xB1"), "%E7%AE%B1");
}

TEST(FileSafeIdTest, NoHiddenOrDotNames) {
  EXPECT_EQ(FileSafeId(".."), "%2E.");
  EXPECT_EQ(FileSafeId(".cloudgi"), "%2Ecloudgi");
  EXPECT_EQ(FileSafeId(""), "%00");
}

TEST(FileSafeIdTest, LongIdsAreShortenedButStayDistinct) {
  const std::string a(400, 'x');
  const std::string b = a + "y";
  EXPECT_LE(FileSafeId(a).size(), 200u);
  EXPECT_NE(FileSafeId(a), FileSafeId(b));
  // Escaping can triple the length; the cap still holds.
  EXPECT_LE(FileSafeId(std::string(300, ' ')).size(), 200u);
}

TEST(AssignFileStemsTest, CaseInsensitiveDuplicatesGetSuffixes) {
  const auto stems = AssignFileStems({"Box", "box", "BOX", "Floor"});
  EXPECT_EQ(stems.at("Box"), "Box");
  EXPECT_EQ(stems.at("box"), "box~2");
  EXPECT_EQ(stems.at("BOX"), "BOX~3");
  EXPECT_EQ(stems.at("Floor"), "Floor");
}

TEST(AssignFileStemsTest, EscapedCollisionsAreSuffixed) {
  // "a/b" and "a__b" map to the same safe name.
  const auto stems = AssignFileStems({"a/b", "a__b"});
  EXPECT_EQ(stems.at("a/b"), "a__b");
  EXPECT_EQ(stems.at("a__b"), "a__b~2");
}

TEST(AssignFileStemsTest, AllStemsUniqueIgnoringCase) {
  std::vector<std::string> ids;
  for (const char* s :
       {"A", "a", "a~2", "A~2", "x/y", "x__y", "X__Y", "caf\xC3\xA9", "CAF\xC3\xA9"}) {
    ids.push_back(s);
  }
  const auto stems = AssignFileStems(ids);
  ASSERT_EQ(stems.size(), ids.size());
  std::set<std::string> lower;
  for (const auto& [id, stem] : stems) {
    EXPECT_TRUE(lower.insert(absl::AsciiStrToLower(stem)).second) << stem;
  }
}

}  // namespace
}  // namespace cloudgi
