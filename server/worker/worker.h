// cloudgi-worker's logic (design §5): one bake job in a child process. Reads a WorkerJob file,
// turns its entities into a Scene, loads meshes and textures from the store's CAS, calls Bake(),
// writes every lightmap's canonical bytes into the CAS and a WorkerResult file. Progress goes
// to `progress_out` in the line protocol of server/worker/protocol.h.
#ifndef CLOUDGI_SERVER_WORKER_WORKER_H_
#define CLOUDGI_SERVER_WORKER_WORKER_H_

#include <cstdint>
#include <cstdio>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "cloudgi/v1/worker.pb.h"
#include "common/image_io.h"
#include "common/lightmap.h"
#include "common/mesh_blob.h"
#include "server/bake/bake.h"
#include "server/bake/bake_record.h"
#include "server/store/cas.h"

namespace cloudgi {

inline constexpr int64_t kStreamMeshesAboveBytes = int64_t{256} << 20;

struct WorkerArgs {
  std::string store_dir;
  std::string job_file;
  std::string result_file;
  // Serve: open and warm the Vulkan device first (WarmDevice), then bake the jobs named on
  // stdin one after another (server/worker/protocol.h).
  bool serve = false;
  // The bound of <store>/derived, the shadow maps kept for later bakes (derived_cache.h).
  int64_t derived_cache_bytes = int64_t{2} << 30;
  // A job whose meshes' blobs are more than this reads them from the CAS as the bake needs them
  // (server/bake/mesh_source.h) instead of loading them all first.
  int64_t stream_meshes_above_bytes = kStreamMeshesAboveBytes;
};

// Parses `--store DIR (--job FILE --result FILE | --serve) [--derived-cache-mb N]
// [--stream-meshes-above-mb N]`; INVALID_ARGUMENT on anything else.
absl::StatusOr<WorkerArgs> ParseWorkerArgs(int argc, char** argv);

// What a serving worker keeps of its last job for the next, decoded and by digest hash: a digest
// names its bytes, so an entry is exactly what reading and decoding the blob again would give.
// The next job takes the entries it names (LoadBakeInput, LoadBakeBase); RunWorker then keeps
// that job's, up to kBlobMemoBytes.
struct BlobMemo {
  std::map<std::string, MeshData> meshes;
  std::map<std::string, Image8> textures;
  std::map<std::string, Lightmap> lightmaps;  // by the digest of their canonical bytes
  std::string record_hash;                    // the digest of `record`'s encoding
  std::optional<BakeRecord> record;

  int64_t Bytes() const;
};
inline constexpr int64_t kBlobMemoBytes = int64_t{256} << 20;

// Loads every mesh and texture the scene references (errors name the model/material), taking
// those `memo` (may be null) holds out of it. With `stream` (may be null), when the scene's
// distinct mesh blobs are more than `stream_above` bytes, no mesh is loaded: `*stream` is set
// to a MeshSource reading them from `cas` (which must outlive it) and the input reads through it.
absl::StatusOr<BakeInput> LoadBakeInput(const Cas& cas, const v1::WorkerJob& job,
                                        BlobMemo* memo = nullptr,
                                        std::unique_ptr<MeshSource>* stream = nullptr,
                                        int64_t stream_above = kStreamMeshesAboveBytes);

// The entities that differ between two revisions, for an incremental bake: a material's edit
// counts as an edit of every model that uses it in either revision.
SceneChanges DiffRevisions(const std::vector<v1::Entity>& before, const Scene& before_scene,
                           const std::vector<v1::Entity>& after, const Scene& after_scene);

// The job's base as the baker needs it; nullopt (a full bake, with the reason in `*why`) when
// its revision or record cannot be read.
// `memo` (may be null): the record is taken out of it when it is the base's, and its lightmaps
// are read from it first (it must then outlive the BakeBase).
std::optional<BakeBase> LoadBakeBase(const Cas& cas, const v1::WorkerJob& job, const Scene& scene,
                                     std::string* why, BlobMemo* memo = nullptr);

// Runs the whole job; the result file exists only when this returns OK. A serving worker runs
// the jobs `job_in` names until EOF, each ended by a line on `progress_out`, and returns OK.
absl::Status RunWorker(WorkerArgs args, std::FILE* progress_out, std::FILE* job_in = stdin);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_WORKER_WORKER_H_
