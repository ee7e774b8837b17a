// Where a bake's meshes come from when the caller does not hold them (BakeInput::meshes): loaded
// on demand, e.g. from the store's blobs, and kept in a cache of bounded size.
//
// Why: a scene's meshes grow with the world, and a tiled bake reads only a tile's neighbourhood
// at a time (the whole-scene stages read each mesh once, in scene order). Held in memory for the
// whole bake they were the largest input that grew with the world, and with real content (not
// the benchmark city's boxes) far larger than everything else the bake holds (docs/tiles.md).
#ifndef CLOUDGI_SERVER_BAKE_MESH_SOURCE_H_
#define CLOUDGI_SERVER_BAKE_MESH_SOURCE_H_

#include <cstdint>
#include <functional>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "absl/status/statusor.h"
#include "common/digest.h"
#include "common/mesh_blob.h"

namespace cloudgi {

// The bytes a decoded mesh holds (its arrays).
int64_t MeshBytes(const MeshData& mesh);

// What a cached mesh counts against the cache at least: a small mesh's arrays, made and dropped
// all through a bake, sit scattered among its large blocks and keep whole pages resident.
inline constexpr int64_t kMinCachedMeshBytes = 16 << 10;

class MeshSource {
 public:
  // Decodes the mesh with this digest; errors name it.
  using Loader = std::function<absl::StatusOr<MeshData>(const Digest& digest)>;

  // `cache_bytes`: the most the cache keeps (MeshBytes of its meshes); SetCacheBytes changes it.
  MeshSource(Loader load, int64_t cache_bytes);

  // The mesh, from the cache or loaded into it; the least recently used meshes beyond the
  // cache's size leave it. A mesh that has left lives on while a caller holds it. Thread-safe.
  absl::StatusOr<std::shared_ptr<const MeshData>> Get(const Digest& digest) const;

  // A bake sizes the cache by its plan (memory_plan.h): what its largest tile reads.
  void SetCacheBytes(int64_t bytes);
  int64_t cache_bytes() const;

  int64_t loads() const;  // meshes loaded so far (a mesh that left and came back counts again)
  int64_t cached_bytes() const;

 private:
  struct Entry {
    std::shared_ptr<const MeshData> mesh;
    int64_t bytes = 0;
    std::list<std::string>::iterator use;  // its place in uses_
  };
  void Trim() const;  // mu_ held

  Loader load_;
  mutable std::mutex mu_;
  int64_t cache_bytes_ = 0;
  mutable std::map<std::string, Entry> cached_;  // by hash
  mutable std::list<std::string> uses_;          // hashes, most recently used first
  mutable int64_t held_ = 0, loads_ = 0;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_MESH_SOURCE_H_
