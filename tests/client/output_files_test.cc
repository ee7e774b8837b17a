#include "client/output_files.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "common/image_files.h"
#include "common/image_io.h"

namespace cloudgi {
namespace {

namespace fs = std::filesystem;

class OutputFilesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("cloudgi_out_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  static Lightmap Ramp(int w, int h) {
    Lightmap lm{"m", w, h, std::vector<uint16_t>(size_t{3} * w * h)};
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) lm.Set(x, y, glm::vec3(x, y, 0.5f));
    }
    return lm;
  }
  fs::path dir_;
};

TEST_F(OutputFilesTest, ManifestRoundTripsWithUnitsAndUvSet) {
  Manifest m{"cornell",
             "rev1",
             {{"Floor", "lightmaps/Floor.exr", 32, 32, "abc"}},
             {{"Lamp", "too bright"}}};
  ASSERT_TRUE(WriteManifest(dir_.string(), m).ok());
  std::ifstream in(dir_ / "lightmaps.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["models"][0]["uv_set"], "TEXCOORD_1");
  EXPECT_EQ(j["models"][0]["units"], "E/pi cd/m^2 linear");
  EXPECT_EQ(j["revision"], "rev1");
  absl::StatusOr<Manifest> back = ReadManifest(dir_.string());
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->models.size(), 1u);
  EXPECT_EQ(back->models[0].file, "lightmaps/Floor.exr");
  EXPECT_EQ(back->models[0].width, 32);
  EXPECT_EQ(back->models[0].digest, "abc");
  ASSERT_EQ(back->warnings.size(), 1u);
  EXPECT_EQ(back->warnings[0].message, "too bright");
}

TEST_F(OutputFilesTest, ManifestRecordsReuseOnlyForReusedLightmaps) {
  Manifest m{"cornell", "rev2", {{"Floor", "lightmaps/Floor.exr", 32, 32, "abc"}}, {}};
  m.models.push_back({"Wall", "lightmaps/Wall.exr", 16, 16, "def", "rev1", 0.0031});
  m.base_revision = "rev1";
  m.models_rebaked = 1;
  m.models_reused = 1;
  ASSERT_TRUE(WriteManifest(dir_.string(), m).ok());
  std::ifstream in(dir_ / "lightmaps.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_FALSE(j["models"][0].contains("reused_from"));
  EXPECT_FALSE(j["models"][0].contains("reuse_bound"));
  EXPECT_EQ(j["models"][1]["reused_from"], "rev1");
  EXPECT_DOUBLE_EQ(j["models"][1]["reuse_bound"].get<double>(), 0.0031);
  EXPECT_EQ(j["base_revision"], "rev1");
  EXPECT_EQ(j["models_rebaked"], 1);
  EXPECT_EQ(j["models_reused"], 1);
  absl::StatusOr<Manifest> back = ReadManifest(dir_.string());
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->models.size(), 2u);
  EXPECT_TRUE(back->models[0].reused_from.empty());
  EXPECT_EQ(back->models[1].reused_from, "rev1");
  EXPECT_DOUBLE_EQ(back->models[1].reuse_bound, 0.0031);
  EXPECT_EQ(back->base_revision, "rev1");
  EXPECT_EQ(back->models_rebaked, 1);
  EXPECT_EQ(back->models_reused, 1);
}

TEST_F(OutputFilesTest, ManifestFromBeforeIncrementalBakesStillReads) {
  std::ofstream(dir_ / "lightmaps.json") << R"({"scene_id": "s", "revision": "r",
      "models": [{"id": "A", "file": "lightmaps/A.exr", "width": 8, "height": 4,
                  "uv_set": "TEXCOORD_1", "digest": "abc", "units": "E/pi cd/m^2 linear"}],
      "warnings": []})";
  absl::StatusOr<Manifest> m = ReadManifest(dir_.string());
  ASSERT_TRUE(m.ok()) << m.status();
  ASSERT_EQ(m->models.size(), 1u);
  EXPECT_EQ(m->models[0].digest, "abc");
  EXPECT_TRUE(m->models[0].reused_from.empty());
  EXPECT_TRUE(m->base_revision.empty());
  EXPECT_EQ(m->models_rebaked, 0);
  EXPECT_EQ(m->models_reused, 0);
  // A reuse key of the wrong type is malformed, naming the model.
  std::ofstream(dir_ / "lightmaps.json") << R"({"scene_id": "s", "revision": "r",
      "models": [{"id": "A", "file": "f", "width": 8, "height": 4, "digest": "abc",
                  "reused_from": "r0", "reuse_bound": "small"}]})";
  m = ReadManifest(dir_.string());
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.status().message().find("'A'"), absl::string_view::npos) << m.status();
}

TEST_F(OutputFilesTest, MalformedManifestIsAnError) {
  std::ofstream(dir_ / "lightmaps.json")
      << R"({"scene_id":"s","revision":"r","models":[{"id":1}]})";
  absl::StatusOr<Manifest> m = ReadManifest(dir_.string());
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.status().message().find("lightmaps.json"), absl::string_view::npos);
}

TEST_F(OutputFilesTest, ExrWriteIsAtomicAndVerifiable) {
  const Lightmap lm = Ramp(8, 4);
  const std::string path = (dir_ / "lightmaps" / "A.exr").string();
  ASSERT_TRUE(WriteLightmapExrAtomically(lm, path).ok());
  // Only the final file: no temp file left behind.
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir_ / "lightmaps")) {
    EXPECT_EQ(e.path().filename(), "A.exr");
    ++files;
  }
  EXPECT_EQ(files, 1);

  Manifest m{"s",
             "r",
             {{"A", "lightmaps/A.exr", 8, 4, LightmapDigest(lm).hash},
              {"Gone", "lightmaps/Gone.exr", 8, 4, LightmapDigest(lm).hash},
              {"Evil", "../outside.exr", 8, 4, LightmapDigest(lm).hash}},
             {}};
  auto verified = VerifiedLightmaps(dir_.string(), m);
  ASSERT_EQ(verified.size(), 1u);
  EXPECT_EQ(verified.at("A").digest, LightmapDigest(lm));
  EXPECT_EQ(verified.at("A").lightmap.width, 8);

  // An edited file no longer matches its digest and is not trusted.
  Lightmap other = Ramp(8, 4);
  other.Set(0, 0, glm::vec3(9.0f));
  ASSERT_TRUE(WriteLightmapExr(other, path).ok());
  EXPECT_TRUE(VerifiedLightmaps(dir_.string(), m).empty());
}

TEST_F(OutputFilesTest, WriteFileAtomicallyReplaces) {
  const std::string path = (dir_ / "sub" / "f.txt").string();
  ASSERT_TRUE(WriteFileAtomically(path, "one").ok());
  ASSERT_TRUE(WriteFileAtomically(path, "two").ok());
  std::ifstream in(path);
  std::string s;
  in >> s;
  EXPECT_EQ(s, "two");
}

}  // namespace
}  // namespace cloudgi
