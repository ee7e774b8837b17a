// BlobMemo (server/worker/worker.h): what a serving worker keeps of its last job. A job takes
// the entries its digests name instead of reading the CAS, and reads the CAS for the rest.
#include <gtest/gtest.h>

#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/digest.h"
#include "common/status_macros.h"
#include "server/bake/bake_record.h"
#include "server/service/convert.h"
#include "server/store/cas.h"
#include "server/worker/worker.h"
#include "tests/service/service_test_util.h"

namespace cloudgi {
namespace {

class WorkerMemoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("cloudgi_worker_memo_test");
    absl::StatusOr<std::unique_ptr<Cas>> cas = Cas::Open(dir_.string());
    ASSERT_TRUE(cas.ok()) << cas.status();
    cas_ = *std::move(cas);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // A job of the one-quad scene whose mesh blob is in the CAS.
  v1::WorkerJob QuadJob() {
    absl::StatusOr<Digest> mesh = cas_->Put(EncodeMesh(testing::QuadMesh()));
    EXPECT_TRUE(mesh.ok());
    v1::WorkerJob job;
    for (v1::Entity& e : SceneToEntities(testing::QuadScene(*mesh, glm::vec3(0, 1, 0), 10))) {
      *job.add_entities() = std::move(e);
    }
    return job;
  }

  std::filesystem::path dir_;
  std::unique_ptr<Cas> cas_;
};

TEST_F(WorkerMemoTest, AJobTakesTheMeshesItsDigestsName) {
  const v1::WorkerJob job = QuadJob();
  const std::string hash = DigestOf(EncodeMesh(testing::QuadMesh())).hash;
  absl::StatusOr<BakeInput> read = LoadBakeInput(*cas_, job);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->meshes.at(hash).positions, testing::QuadMesh().positions);
  // A memo entry under the digest is taken as it is (here a marker no blob decodes to); one
  // under another digest stays, for nobody.
  BlobMemo memo;
  memo.meshes[hash].positions = {glm::vec3(7.0f)};
  memo.meshes["other"].positions = {glm::vec3(8.0f)};
  absl::StatusOr<BakeInput> taken = LoadBakeInput(*cas_, job, &memo);
  ASSERT_TRUE(taken.ok()) << taken.status();
  EXPECT_EQ(taken->meshes.at(hash).positions, std::vector<glm::vec3>{glm::vec3(7.0f)});
  EXPECT_EQ(memo.meshes.count(hash), 0u) << "moved out, not copied";
  EXPECT_EQ(memo.meshes.count("other"), 1u);
}

// A job whose mesh blobs are over the threshold loads none: the bake reads them from the CAS
// through a MeshSource, and a blob gone from the CAS is an error naming the model.
TEST_F(WorkerMemoTest, AJobOverTheStreamingThresholdReadsItsMeshesFromTheStore) {
  const v1::WorkerJob job = QuadJob();
  std::unique_ptr<MeshSource> stream;
  BlobMemo memo;
  absl::StatusOr<BakeInput> read = LoadBakeInput(*cas_, job, &memo, &stream, 0);
  ASSERT_TRUE(read.ok()) << read.status();
  ASSERT_NE(stream, nullptr);
  EXPECT_EQ(read->mesh_source, stream.get());
  EXPECT_TRUE(read->meshes.empty());
  ASSERT_EQ(read->scene.models.size(), 1u);
  const Model& model = read->scene.models.begin()->second;
  absl::StatusOr<std::shared_ptr<const MeshData>> mesh = MeshOf(*read, model);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  EXPECT_EQ((*mesh)->positions, testing::QuadMesh().positions);
  EXPECT_EQ((*mesh)->indices, testing::QuadMesh().indices);
  // Under the threshold, every mesh is loaded as before.
  std::unique_ptr<MeshSource> none;
  absl::StatusOr<BakeInput> loaded = LoadBakeInput(*cas_, job, &memo, &none, int64_t{1} << 30);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(none, nullptr);
  EXPECT_EQ(loaded->meshes.size(), 1u);
  // The blob gone: the bake's reading fails with the store's code, naming the model.
  std::filesystem::remove(cas_->PathOf(model.mesh.hash));
  MeshSource fresh(
      [this](const Digest& d) -> absl::StatusOr<MeshData> {
        ASSIGN_OR_RETURN(const std::string bytes, cas_->ReadBlob(d, int64_t{1} << 20));
        return DecodeMesh(bytes);
      },
      0);
  BakeInput gone = *read;
  gone.mesh_source = &fresh;
  absl::StatusOr<std::shared_ptr<const MeshData>> missing = MeshOf(gone, model);
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound) << missing.status();
  EXPECT_NE(missing.status().message().find(absl::StrCat("model '", model.id, "'")),
            std::string::npos)
      << missing.status();
}

TEST_F(WorkerMemoTest, TheBaseTakesItsRecordAndReadsItsLightmapsFromTheMemo) {
  v1::WorkerJob job = QuadJob();
  BakeRecord record;
  record.models["Quad"].mean_irradiance = 2.5;
  absl::StatusOr<Digest> record_digest = cas_->Put(EncodeBakeRecord(record));
  ASSERT_TRUE(record_digest.ok());
  Lightmap stored{"Quad", 2, 1, std::vector<uint16_t>(6, FloatToHalf(1.0f))};
  absl::StatusOr<Digest> lightmap_digest = cas_->Put(EncodeLightmap(stored));
  ASSERT_TRUE(lightmap_digest.ok());
  v1::WorkerBase* base = job.mutable_base();
  base->set_revision("r0");
  *base->mutable_entities() = job.entities();
  *base->mutable_result()->mutable_record() = ToProto(*record_digest);
  v1::WorkerLightmap* lm = base->mutable_result()->add_lightmaps();
  lm->set_model_id("Quad");
  *lm->mutable_digest() = ToProto(*lightmap_digest);
  absl::StatusOr<Scene> scene =
      EntitiesToScene(std::vector<v1::Entity>(job.entities().begin(), job.entities().end()));
  ASSERT_TRUE(scene.ok());

  std::string why;
  std::optional<BakeBase> read = LoadBakeBase(*cas_, job, *scene, &why);
  ASSERT_TRUE(read.has_value()) << why;
  EXPECT_EQ(read->record.models.at("Quad").mean_irradiance, 2.5);
  absl::StatusOr<Lightmap> from_cas = read->lightmap("Quad");
  ASSERT_TRUE(from_cas.ok()) << from_cas.status();
  EXPECT_EQ(from_cas->texels, stored.texels);

  // Markers under the same digests: the memo's are what the base holds.
  BlobMemo memo;
  memo.record_hash = record_digest->hash;
  memo.record.emplace().models["Quad"].mean_irradiance = 4.0;
  memo.lightmaps[lightmap_digest->hash] = Lightmap{"", 1, 1, {1, 2, 3}};
  std::optional<BakeBase> held = LoadBakeBase(*cas_, job, *scene, &why, &memo);
  ASSERT_TRUE(held.has_value()) << why;
  EXPECT_EQ(held->record.models.at("Quad").mean_irradiance, 4.0);
  EXPECT_FALSE(memo.record.has_value()) << "moved out, not copied";
  absl::StatusOr<Lightmap> from_memo = held->lightmap("Quad");
  ASSERT_TRUE(from_memo.ok()) << from_memo.status();
  EXPECT_EQ(from_memo->texels, (std::vector<uint16_t>{1, 2, 3}));
  EXPECT_EQ(from_memo->model_id, "Quad");

  // A memo of another record is not taken.
  BlobMemo stale;
  stale.record_hash = "another";
  stale.record.emplace();
  std::optional<BakeBase> other = LoadBakeBase(*cas_, job, *scene, &why, &stale);
  ASSERT_TRUE(other.has_value()) << why;
  EXPECT_EQ(other->record.models.at("Quad").mean_irradiance, 2.5);
  EXPECT_TRUE(stale.record.has_value());
}

TEST(BlobMemoTest, BytesCountTheDecodedData) {
  BlobMemo memo;
  EXPECT_EQ(memo.Bytes(), 0);
  memo.meshes["m"].positions.resize(10);
  memo.textures["t"].rgba.resize(100);
  memo.lightmaps["l"].texels.resize(30);
  EXPECT_EQ(memo.Bytes(), 10 * 12 + 100 + 30 * 2);
}

}  // namespace
}  // namespace cloudgi
