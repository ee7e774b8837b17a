// MeshSource (server/bake/mesh_source.h): meshes loaded as the bake reads them, the most recently
// used kept up to the cache's size; MeshOf's precedence and errors.
#include "server/bake/mesh_source.h"

#include <gtest/gtest.h>

#include <map>
#include <string>

#include "server/bake/bake.h"

namespace cloudgi {
namespace {

// A mesh of `n` vertices whose first position's x is `tag`: 12 n bytes (MeshBytes).
MeshData Tagged(float tag, size_t n) {
  MeshData m;
  m.positions.assign(n, glm::vec3(0.0f));
  m.positions[0].x = tag;
  return m;
}

// A source of meshes "a", "b", "c", ... (2,000 vertices, 24,000 bytes each, over
// kMinCachedMeshBytes), counting loads; "tiny" has 1 vertex.
struct Counted {
  std::map<std::string, int> loads;
  MeshSource source{[this](const Digest& d) -> absl::StatusOr<MeshData> {
                      ++loads[d.hash];
                      if (d.hash == "broken") return absl::DataLossError("blob broken: 3 bytes");
                      return Tagged(static_cast<float>(d.hash[0]), d.hash == "tiny" ? 1 : 2000);
                    },
                    0};
};

float TagOf(const absl::StatusOr<std::shared_ptr<const MeshData>>& mesh) {
  EXPECT_TRUE(mesh.ok()) << mesh.status();
  return mesh.ok() ? (*mesh)->positions[0].x : -1.0f;
}

TEST(MeshSourceTest, KeepsTheMostRecentlyUsedUpToItsSize) {
  Counted c;
  c.source.SetCacheBytes(2 * 24000);  // two meshes
  EXPECT_EQ(MeshBytes(Tagged(0, 2000)), 24000);
  EXPECT_EQ(TagOf(c.source.Get({"a", 1})), 'a');
  EXPECT_EQ(TagOf(c.source.Get({"b", 1})), 'b');
  EXPECT_EQ(TagOf(c.source.Get({"a", 1})), 'a');  // cached; now a is the most recent
  EXPECT_EQ(TagOf(c.source.Get({"c", 1})), 'c');  // b leaves
  EXPECT_EQ(c.source.cached_bytes(), 2 * 24000);
  EXPECT_EQ(TagOf(c.source.Get({"a", 1})), 'a');
  EXPECT_EQ(TagOf(c.source.Get({"b", 1})), 'b');  // loaded again; c leaves
  EXPECT_EQ(c.loads["a"], 1);
  EXPECT_EQ(c.loads["b"], 2);
  EXPECT_EQ(c.loads["c"], 1);
  EXPECT_EQ(c.source.loads(), 4);
  c.source.SetCacheBytes(24000);  // shrinking drops the least recent at once
  EXPECT_EQ(c.source.cached_bytes(), 24000);
  EXPECT_EQ(TagOf(c.source.Get({"b", 1})), 'b');
  EXPECT_EQ(c.loads["b"], 2);
}

TEST(MeshSourceTest, ASmallMeshCountsAtLeastKMinCachedMeshBytes) {
  Counted c;
  c.source.SetCacheBytes(kMinCachedMeshBytes + 24000);
  EXPECT_EQ(TagOf(c.source.Get({"tiny", 1})), 't');
  EXPECT_EQ(c.source.cached_bytes(), kMinCachedMeshBytes) << "12 bytes of arrays";
  EXPECT_EQ(TagOf(c.source.Get({"a", 1})), 'a');
  EXPECT_EQ(c.source.cached_bytes(), kMinCachedMeshBytes + 24000);
  EXPECT_EQ(TagOf(c.source.Get({"b", 1})), 'b');  // tiny leaves first, then a
  EXPECT_EQ(c.source.cached_bytes(), 24000);
  EXPECT_EQ(TagOf(c.source.Get({"tiny", 1})), 't');
  EXPECT_EQ(c.loads["tiny"], 2);
}

TEST(MeshSourceTest, AMeshThatLeftLivesWhileHeld) {
  Counted c;  // cache size 0: only the mesh just read stays
  absl::StatusOr<std::shared_ptr<const MeshData>> held = c.source.Get({"a", 1});
  ASSERT_TRUE(held.ok());
  EXPECT_EQ(TagOf(c.source.Get({"b", 1})), 'b');
  EXPECT_EQ(c.source.cached_bytes(), 24000) << "a left the cache";
  EXPECT_EQ((*held)->positions.size(), 2000u);
  EXPECT_EQ((*held)->positions[0].x, 'a');
}

TEST(MeshSourceTest, MeshOfTakesTheInputsMeshesFirstAndNamesTheModelInErrors) {
  Counted c;
  BakeInput in;
  Model& held = in.scene.models["held"];
  held.id = "held", held.name = "held mesh", held.mesh = {"a", 1};
  in.meshes["a"] = Tagged(42.0f, 3);
  Model& broken = in.scene.models["broken"];
  broken.id = "broken", broken.name = "crate", broken.mesh = {"broken", 3};
  // Without a source, a mesh the input lacks is not found.
  absl::StatusOr<std::shared_ptr<const MeshData>> none = MeshOf(in, broken);
  EXPECT_EQ(none.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(none.status().message().find("model 'broken'"), std::string::npos) << none.status();
  in.mesh_source = &c.source;
  EXPECT_EQ(TagOf(MeshOf(in, held)), 42.0f);
  EXPECT_EQ(c.loads["a"], 0) << "the input's own mesh is not loaded";
  // The source's error keeps its code and gains the model and mesh names.
  absl::StatusOr<std::shared_ptr<const MeshData>> bad = MeshOf(in, broken);
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(bad.status().message().find("model 'broken' mesh 'crate'"), std::string::npos)
      << bad.status();
  EXPECT_NE(bad.status().message().find("blob broken: 3 bytes"), std::string::npos) << bad.status();
}

}  // namespace
}  // namespace cloudgi
