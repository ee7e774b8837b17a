// The derived-data cache (server/store/derived_cache.h): entries round-trip, builds do not share
// entries, damage is a miss, and Trim keeps the most recently used entries within the bound.
#include "server/store/derived_cache.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace cloudgi {
namespace {

namespace fs = std::filesystem;

fs::path MakeTempDir() {
  std::string path = (fs::temp_directory_path() / "cloudgi_derived_test_XXXXXX").string();
  EXPECT_NE(mkdtemp(path.data()), nullptr);
  return path;
}

// The one entry file under `dir` (tests put one entry at a time).
fs::path OnlyEntry(const fs::path& dir) {
  fs::path found;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) found = e.path();
  }
  return found;
}

TEST(DerivedCacheTest, EntriesRoundTripAndBuildsDoNotShare) {
  const fs::path dir = MakeTempDir();
  absl::StatusOr<DerivedCache> a = DerivedCache::Open((dir / "d").string(), "build-a", 1 << 20);
  absl::StatusOr<DerivedCache> b = DerivedCache::Open((dir / "d").string(), "build-b", 1 << 20);
  ASSERT_TRUE(a.ok() && b.ok()) << a.status() << b.status();
  EXPECT_FALSE(a->Get("k").has_value());
  const std::string bytes("\0\1\2 shadow texels \377", 20);
  ASSERT_TRUE(a->Put("k", bytes).ok());
  EXPECT_EQ(a->Get("k"), bytes);
  EXPECT_FALSE(b->Get("k").has_value()) << "another build's salt names another entry";
  EXPECT_FALSE(a->Get("other").has_value());
  ASSERT_TRUE(a->Put("k", "replaced").ok());
  EXPECT_EQ(a->Get("k"), "replaced");
  ASSERT_TRUE(a->Put("empty", "").ok());
  EXPECT_EQ(a->Get("empty"), "");
  EXPECT_EQ(a->hits(), 3);
  EXPECT_EQ(a->misses(), 2);
  fs::remove_all(dir);
}

TEST(DerivedCacheTest, ADamagedOrTruncatedEntryIsAMissAndIsRemoved) {
  const fs::path dir = MakeTempDir();
  absl::StatusOr<DerivedCache> c = DerivedCache::Open(dir.string(), "b", 1 << 20);
  ASSERT_TRUE(c.ok()) << c.status();
  const std::string bytes(4096, 'x');
  ASSERT_TRUE(c->Put("k", bytes).ok());
  const fs::path entry = OnlyEntry(dir);
  {  // one flipped byte in the payload
    std::fstream f(entry, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(1000);
    f.put('y');
  }
  EXPECT_FALSE(c->Get("k").has_value());
  EXPECT_FALSE(fs::exists(entry)) << "a damaged entry is removed";
  ASSERT_TRUE(c->Put("k", bytes).ok());
  fs::resize_file(OnlyEntry(dir), 2000);  // a torn write
  EXPECT_FALSE(c->Get("k").has_value());
  ASSERT_TRUE(c->Put("k", bytes).ok());
  EXPECT_EQ(c->Get("k"), bytes);
  fs::remove_all(dir);
}

TEST(DerivedCacheTest, TrimKeepsTheMostRecentlyUsedWithinTheBound) {
  const fs::path dir = MakeTempDir();
  // Three 1000-byte entries (+ 32-byte headers) in a cache bounded at a little over two.
  absl::StatusOr<DerivedCache> c = DerivedCache::Open(dir.string(), "b", 2 * 1032 + 100);
  ASSERT_TRUE(c.ok()) << c.status();
  ASSERT_TRUE(c->Put("old", std::string(1000, 'o')).ok());
  ASSERT_TRUE(c->Put("mid", std::string(1000, 'm')).ok());
  ASSERT_TRUE(c->Put("new", std::string(1000, 'n')).ok());
  // Ages by mtime: "old" an hour ago, "mid" a minute ago; then a hit makes "old" the newest.
  const auto age = [&](const std::string& key, int seconds) {
    for (const auto& e : fs::recursive_directory_iterator(dir)) {
      if (!e.is_regular_file()) continue;
      std::ifstream in(e.path(), std::ios::binary);
      std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      if (text.size() == 1032 && text[32] == key[0]) {
        fs::last_write_time(e.path(),
                            fs::file_time_type::clock::now() - std::chrono::seconds(seconds));
      }
    }
  };
  age("old", 3600);
  age("mid", 60);
  ASSERT_TRUE(c->Get("old").has_value());  // touched: now the most recent
  absl::StatusOr<int64_t> held = c->Trim();
  ASSERT_TRUE(held.ok()) << held.status();
  EXPECT_EQ(*held, 2 * 1032);
  EXPECT_TRUE(c->Get("old").has_value());
  EXPECT_FALSE(c->Get("mid").has_value()) << "the least recently used goes first";
  EXPECT_TRUE(c->Get("new").has_value());
  fs::remove_all(dir);
}

}  // namespace
}  // namespace cloudgi
