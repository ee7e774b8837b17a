#include "client/sync_state.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

namespace cloudgi {
namespace {

namespace fs = std::filesystem;

EntityDigests Entities(std::initializer_list<std::pair<const char*, const char*>> kv) {
  EntityDigests out;
  for (const auto& [id, digest] : kv) out[std::string("model/") + id] = {1, id, digest};
  return out;
}

TEST(DiffEntitiesTest, UnchangedSceneGivesEmptyPatch) {
  const EntityDigests e = Entities({{"Floor", "aa"}, {"Box", "bb"}});
  const EntityDiff diff = DiffEntities(e, e);
  EXPECT_TRUE(diff.empty());
}

TEST(DiffEntitiesTest, AddedChangedAndRemoved) {
  const EntityDigests base = Entities({{"Floor", "aa"}, {"Box", "bb"}, {"Old", "cc"}});
  const EntityDigests cur = Entities({{"Floor", "aa"}, {"Box", "b2"}, {"New", "dd"}});
  const EntityDiff diff = DiffEntities(cur, base);
  EXPECT_EQ(diff.upserts, (std::vector<std::string>{"model/Box", "model/New"}));
  EXPECT_EQ(diff.removals, (std::vector<std::string>{"model/Old"}));
}

TEST(DiffEntitiesTest, EmptyBaseSendsEverything) {
  const EntityDigests cur = Entities({{"B", "1"}, {"A", "2"}});
  const EntityDiff diff = DiffEntities(cur, {});
  EXPECT_EQ(diff.upserts, (std::vector<std::string>{"model/A", "model/B"}));
  EXPECT_TRUE(diff.removals.empty());
}

class SyncStateFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("cloudgi_state_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(SyncStateFileTest, MissingFileIsEmptyState) {
  absl::StatusOr<SyncState> s = LoadSyncState(dir_.string());
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_TRUE(s->revision.empty());
  EXPECT_TRUE(s->entities.empty());
}

TEST_F(SyncStateFileTest, RoundTrips) {
  SyncState s{"cornell", "embedded:/tmp/x", "abc123", Entities({{"Floor", "aa"}})};
  s.entities["light/Lamp"] = {3, "Lamp", "ff"};
  ASSERT_TRUE(SaveSyncState(dir_.string(), s).ok());
  absl::StatusOr<SyncState> back = LoadSyncState(dir_.string());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->scene_id, "cornell");
  EXPECT_EQ(back->server, "embedded:/tmp/x");
  EXPECT_EQ(back->revision, "abc123");
  EXPECT_EQ(back->entities, s.entities);
}

TEST_F(SyncStateFileTest, CorruptFileIsAnErrorNamingIt) {
  fs::create_directories(dir_ / ".cloudgi");
  std::ofstream(dir_ / ".cloudgi" / "state.json") << "{\"scene_id\": 3, \"oops\"";
  absl::StatusOr<SyncState> s = LoadSyncState(dir_.string());
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("state.json"), absl::string_view::npos);

  std::ofstream(dir_ / ".cloudgi" / "state.json")
      << R"({"scene_id":"s","server":"x","revision":"r","entities":{"model/A":{"kind":"1"}}})";
  s = LoadSyncState(dir_.string());
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("model/A"), absl::string_view::npos);
}

TEST(TagNameTest, CharsetHeadAndRevisions) {
  EXPECT_TRUE(ValidateTagName("v1").ok());
  EXPECT_TRUE(ValidateTagName("release-2024.06_rc1").ok());
  EXPECT_TRUE(ValidateTagName(std::string(65, 'a')).ok()) << "not a revision: 65 digits";
  EXPECT_TRUE(ValidateTagName(std::string(64, 'g')).ok()) << "not hex";
  for (const std::string& bad :
       {std::string(""), std::string("a b"), std::string("a/b"), std::string("t\u00e9"),
        std::string("HEAD"), std::string(64, 'f'), std::string(64, 'F')}) {
    const absl::Status st = ValidateTagName(bad);
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(st.message().find("'" + bad + "'"), absl::string_view::npos) << st;
  }
  EXPECT_TRUE(IsRevisionDigest(std::string(64, '0')));
  EXPECT_FALSE(IsRevisionDigest(std::string(64, 'A'))) << "the server's digests are lower case";
  EXPECT_FALSE(IsRevisionDigest(std::string(63, '0')));
}

TEST_F(SyncStateFileTest, TagsRoundTripAndRetaggingMoves) {
  const std::string r1(64, '1'), r2(64, '2');
  absl::StatusOr<Tags> tags = LoadTags(dir_.string());
  ASSERT_TRUE(tags.ok()) << tags.status();
  EXPECT_TRUE(tags->empty()) << "no file: no tags";
  ASSERT_TRUE(SaveTag(dir_.string(), "v1", r1).ok());
  ASSERT_TRUE(SaveTag(dir_.string(), "v2", r1).ok());
  ASSERT_TRUE(SaveTag(dir_.string(), "v2", r2).ok());
  tags = LoadTags(dir_.string());
  ASSERT_TRUE(tags.ok()) << tags.status();
  EXPECT_EQ(*tags, (Tags{{"v1", r1}, {"v2", r2}}));
  EXPECT_EQ(TagsPath(dir_.string()), (dir_ / ".cloudgi" / "tags.json").string());
  // The file is the plain {tag: revision} object, and only it is left behind.
  std::ifstream in(TagsPath(dir_.string()));
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_EQ(text.str(), "{\n  \"v1\": \"" + r1 + "\",\n  \"v2\": \"" + r2 + "\"\n}\n");
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir_ / ".cloudgi")) files += e.is_regular_file();
  EXPECT_EQ(files, 1);

  EXPECT_EQ(SaveTag(dir_.string(), "a/b", r1).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(SaveTag(dir_.string(), "v3", "nope").code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(SyncStateFileTest, CorruptTagsAreAnErrorNamingTheFile) {
  fs::create_directories(dir_ / ".cloudgi");
  std::ofstream(dir_ / ".cloudgi" / "tags.json") << "[1, 2";
  absl::StatusOr<Tags> tags = LoadTags(dir_.string());
  ASSERT_FALSE(tags.ok());
  EXPECT_NE(tags.status().message().find("tags.json"), absl::string_view::npos);
  std::ofstream(dir_ / ".cloudgi" / "tags.json") << R"({"v1": "not-a-revision"})";
  tags = LoadTags(dir_.string());
  ASSERT_FALSE(tags.ok());
  EXPECT_NE(tags.status().message().find("'v1'"), absl::string_view::npos) << tags.status();
}

}  // namespace
}  // namespace cloudgi
