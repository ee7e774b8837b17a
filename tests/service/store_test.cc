#include "server/store/store.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <random>

#include "absl/strings/str_cat.h"

namespace cloudgi {
namespace {

class StoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           absl::StrCat("cloudgi_store_test_", ::getpid(), "_", std::random_device()());
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::unique_ptr<Store> Open() {
    auto s = Store::Open(dir_.string());
    EXPECT_TRUE(s.ok()) << s.status();
    return s.ok() ? *std::move(s) : nullptr;
  }
  int TempFiles() const {
    int n = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir_ / "tmp")) n += e.exists();
    return n;
  }
  std::filesystem::path dir_;
};

TEST_F(StoreTest, BlobInvisibleUntilCommitThenReadable) {
  auto store = Open();
  const std::string bytes = "hello lightmaps";
  const Digest d = DigestOf(bytes);
  auto w = store->cas().NewWriter(d, 1 << 20);
  ASSERT_TRUE(w.ok()) << w.status();
  ASSERT_TRUE((*w)->Append(0, bytes.substr(0, 5)).ok());
  ASSERT_TRUE((*w)->Append(5, bytes.substr(5)).ok());
  EXPECT_FALSE(store->cas().Has(d)) << "visible before commit";
  ASSERT_TRUE((*w)->Commit().ok());
  EXPECT_TRUE(store->cas().Has(d));
  EXPECT_FALSE(store->cas().Has(Digest{d.hash, d.size + 1})) << "size is part of the address";
  auto r = store->cas().OpenBlob(d);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(*(*r)->Read(6, 4), "ligh");
  EXPECT_EQ(*(*r)->Read(10, 100), "tmaps");
  EXPECT_EQ(*store->cas().ReadAll(d.hash, 100), bytes);
  EXPECT_EQ(TempFiles(), 0);
}

TEST_F(StoreTest, MismatchIsDataLossAndLeavesNothing) {
  auto store = Open();
  const Digest d = DigestOf("the real content");
  auto w = store->cas().NewWriter(d, 1 << 20);
  ASSERT_TRUE(w.ok());
  ASSERT_TRUE((*w)->Append(0, "the fake content").ok());
  const absl::Status st = (*w)->Commit();
  EXPECT_EQ(st.code(), absl::StatusCode::kDataLoss) << st;
  EXPECT_FALSE(store->cas().Has(d));
  w->reset();
  EXPECT_EQ(TempFiles(), 0);
  // Too many bytes, a short blob and a gap in the offsets are refused too.
  auto w2 = store->cas().NewWriter(Digest{d.hash, 3}, 1 << 20);
  EXPECT_EQ((*w2)->Append(0, "four").code(), absl::StatusCode::kDataLoss);
  auto w3 = store->cas().NewWriter(d, 1 << 20);
  EXPECT_EQ((*w3)->Append(1, "x").code(), absl::StatusCode::kInvalidArgument);
  ASSERT_TRUE((*w3)->Append(0, "the real").ok());
  EXPECT_EQ((*w3)->Commit().code(), absl::StatusCode::kDataLoss);
  EXPECT_FALSE(store->cas().Has(d));
}

// A blob written as it is made (the bake record): stored under its bytes' own digest at
// Commit, nothing visible before, and refused past its limit without leaving a temp file.
TEST_F(StoreTest, ContentWriterStoresUnderTheBytesOwnDigest) {
  auto store = Open();
  const std::string bytes = "a record, entry by entry";
  auto w = store->cas().NewContentWriter(1 << 20);
  ASSERT_TRUE(w.ok()) << w.status();
  ASSERT_TRUE((*w)->Append(0, bytes.substr(0, 9)).ok());
  ASSERT_TRUE((*w)->Append(9, bytes.substr(9)).ok());
  EXPECT_EQ((*w)->Append(3, "x").code(), absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(store->cas().Has(DigestOf(bytes))) << "visible before commit";
  ASSERT_TRUE((*w)->Commit().ok());
  EXPECT_EQ((*w)->digest(), DigestOf(bytes));
  EXPECT_EQ(*store->cas().ReadBlob(DigestOf(bytes), 100), bytes);
  EXPECT_EQ((*w)->Commit().code(), absl::StatusCode::kFailedPrecondition);
  auto over = store->cas().NewContentWriter(4);
  ASSERT_TRUE((*over)->Append(0, "four").ok());
  EXPECT_EQ((*over)->Append(4, "!").code(), absl::StatusCode::kResourceExhausted);
  over->reset();
  EXPECT_EQ(TempFiles(), 0);
}

TEST_F(StoreTest, AbandonedWriterLeavesNoTempFile) {
  auto store = Open();
  {
    auto w = store->cas().NewWriter(DigestOf("abc"), 10);
    ASSERT_TRUE((*w)->Append(0, "ab").ok());
    EXPECT_EQ(TempFiles(), 1);
  }
  EXPECT_EQ(TempFiles(), 0);
}

TEST_F(StoreTest, RejectsBadDigests) {
  auto store = Open();
  EXPECT_EQ(store->cas().NewWriter(Digest{"ABC", 3}, 10).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store->cas().NewWriter(Digest{std::string(64, 'a'), 11}, 10).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(store->cas().Has(Digest{"../../etc/passwd", 1}));
  EXPECT_EQ(store->cas().OpenBlob(DigestOf("nope")).status().code(), absl::StatusCode::kNotFound);
}

TEST_F(StoreTest, ManifestRoundTripAndStrictParse) {
  Manifest m{{"model/a b", std::string(64, '1')}, {"light/sun", std::string(64, '2')}};
  const std::string text = EncodeManifest(m);
  EXPECT_EQ(text, absl::StrCat("light/sun ", std::string(64, '2'), "\nmodel/a b ",
                               std::string(64, '1'), "\n"));
  auto back = DecodeManifest(text);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(*back, m);
  EXPECT_EQ(DecodeManifest("model/x nothex\n").status().code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(DecodeManifest(absl::StrCat("model/x ", std::string(64, '1'))).status().code(),
            absl::StatusCode::kDataLoss);
}

TEST_F(StoreTest, RevisionsAndHeadsSurviveReopen) {
  const Digest manifest = DigestOf("m1");
  {
    auto store = Open();
    ASSERT_TRUE(store->cas().Put("m1").ok());
    RevisionRecord r1{"scene", "rev1", "", manifest, 1.0};
    ASSERT_TRUE(store->db().CommitRevision(r1).ok());
    // A second "first" revision, or one whose parent is not the head, is a conflict.
    RevisionRecord stale{"scene", "rev2", "", manifest, 2.0};
    EXPECT_EQ(store->db().CommitRevision(stale).code(), absl::StatusCode::kAborted);
    RevisionRecord r2{"scene", "rev2", "rev1", manifest, 2.0};
    ASSERT_TRUE(store->db().CommitRevision(r2).ok());
    EXPECT_EQ(store->db().CommitRevision(r2).code(), absl::StatusCode::kAborted);
    ASSERT_TRUE(store->db().PutAction("key", manifest).ok());
    JobRecord job{"job1", "scene", "rev2", "key", JobState::kFailed, "boom", 13};
    ASSERT_TRUE(store->db().PutJob(job).ok());
  }
  auto store = Open();
  EXPECT_EQ(**store->db().Head("scene"), "rev2");
  EXPECT_FALSE(store->db().Head("other")->has_value());
  auto r1 = store->db().GetRevision("scene", "rev1");
  ASSERT_TRUE(r1.ok() && r1->has_value());
  EXPECT_EQ((*r1)->manifest, manifest);
  EXPECT_EQ((*store->db().GetRevision("scene", "rev2"))->parent, "rev1");
  EXPECT_EQ(**store->db().LookupAction("key"), manifest);
  auto job = store->db().GetJob("job1");
  ASSERT_TRUE(job.ok() && job->has_value());
  EXPECT_EQ((*job)->state, JobState::kFailed);
  EXPECT_EQ((*job)->error, "boom");
  EXPECT_EQ((*job)->error_code, 13);
  EXPECT_TRUE(store->cas().Has(manifest));
  EXPECT_EQ(store->LoadManifest("scene", "nope").status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace cloudgi
