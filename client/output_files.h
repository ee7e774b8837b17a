// The files a bake leaves in the output folder (design §4):
//   <out>/lightmaps/<file-safe model id>.exr   linear half-float RGB, E/pi in cd/m^2
//   <out>/lightmaps.json                      the manifest that lists them
// Files are replaced atomically (temp file in the same folder + rename) and only when their
// content changes, so an unchanged lightmap keeps its bytes and mtime.
#ifndef CLOUDGI_CLIENT_OUTPUT_FILES_H_
#define CLOUDGI_CLIENT_OUTPUT_FILES_H_

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/lightmap.h"

namespace cloudgi {

inline constexpr char kLightmapUvSet[] = "TEXCOORD_1";
inline constexpr char kLightmapUnits[] = "E/pi cd/m^2 linear";
inline constexpr char kLightmapDir[] = "lightmaps";

// "lightmaps/<stem>.exr": where a model's lightmap goes, relative to an output or patch folder
// (`stem` from AssignFileStems, client/file_names.h).
inline std::string LightmapFile(const std::string& stem) {
  return std::string(kLightmapDir) + "/" + stem + ".exr";
}

struct ManifestEntry {
  std::string model_id;
  std::string file;  // relative to the output folder, e.g. "lightmaps/Floor.exr"
  int width = 0;
  int height = 0;
  std::string digest;  // lightmap digest hash (canonical pixel data, common/lightmap.h)
  // Incremental bakes (docs/minpatch.md): the server kept this lightmap from the bake of
  // revision `reused_from` instead of re-baking it; `reuse_bound` bounds the model's relative
  // irradiance change since (a fraction of its mean irradiance). Empty = baked for this
  // revision; the JSON then has neither key.
  std::string reused_from;
  double reuse_bound = 0;
};

struct ManifestWarning {
  std::string entity_id;
  std::string message;
};

struct Manifest {
  std::string scene_id;
  std::string revision;
  std::vector<ManifestEntry> models;  // sorted by model id
  std::vector<ManifestWarning> warnings;
  // The bake that produced it (v1::BakeStats): the revision an incremental bake started from
  // (empty = a full bake) and how many lightmaps it re-baked and reused. Manifests written
  // before incremental bakes lack the keys and read back as 0 / empty.
  std::string base_revision;
  int models_rebaked = 0;
  int models_reused = 0;
};

// Writes `bytes` to `path` via a temp file in the same folder and a rename; creates parents.
absl::Status WriteFileAtomically(const std::string& path, const std::string& bytes);

// Writes the lightmap as EXR to `path` atomically (WriteLightmapExr on a temp file + rename).
absl::Status WriteLightmapExrAtomically(const Lightmap& lm, const std::string& path);

absl::Status WriteManifest(const std::string& out_dir, const Manifest& manifest);
// A missing manifest is an empty one; a malformed one is an error naming the file.
absl::StatusOr<Manifest> ReadManifest(const std::string& out_dir);

// A lightmap already in the output folder whose file content matches its manifest digest.
struct ExistingLightmap {
  std::string file;  // relative to the output folder
  Lightmap lightmap;
  Digest digest;
};

// The manifest's lightmaps whose EXR reads back with the digest the manifest records, by model
// id, read on several threads. Files that are missing, unreadable or edited are left out (they
// get re-sent).
std::map<std::string, ExistingLightmap> VerifiedLightmaps(const std::string& out_dir,
                                                          const Manifest& manifest);

// Whether a manifest's `file` names a path inside the output folder (relative, no "..").
bool IsOutputFile(const std::string& file);

// Calls fn(0) .. fn(n - 1), each once, on up to hardware_concurrency() threads (at most 8); fn
// must be safe to run concurrently for different indices.
void ForEachInParallel(size_t n, const std::function<void(size_t)>& fn);

}  // namespace cloudgi

#endif  // CLOUDGI_CLIENT_OUTPUT_FILES_H_
