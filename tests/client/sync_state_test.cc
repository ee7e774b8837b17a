#include "client/sync_state.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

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

}  // namespace
}  // namespace cloudgi
