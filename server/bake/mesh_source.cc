#include "server/bake/mesh_source.h"

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "server/bake/bake.h"

namespace cloudgi {

int64_t MeshBytes(const MeshData& mesh) {
  const auto bytes = [](const auto& v) { return static_cast<int64_t>(v.size() * sizeof(v[0])); };
  return bytes(mesh.positions) + bytes(mesh.normals) + bytes(mesh.uv0) + bytes(mesh.uv1) +
         bytes(mesh.indices) + bytes(mesh.primitives);
}

MeshSource::MeshSource(Loader load, int64_t cache_bytes)
    : load_(std::move(load)), cache_bytes_(cache_bytes) {}

absl::StatusOr<std::shared_ptr<const MeshData>> MeshSource::Get(const Digest& digest) const {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (const auto it = cached_.find(digest.hash); it != cached_.end()) {
      uses_.splice(uses_.begin(), uses_, it->second.use);
      return it->second.mesh;
    }
  }
  // Loaded without the lock: another thread may load the same mesh meanwhile; the first to
  // come back keeps its copy.
  ASSIGN_OR_RETURN(MeshData loaded, load_(digest));
  auto mesh = std::make_shared<const MeshData>(std::move(loaded));
  std::lock_guard<std::mutex> lock(mu_);
  ++loads_;
  const auto [it, fresh] = cached_.try_emplace(digest.hash);
  if (!fresh) {
    uses_.splice(uses_.begin(), uses_, it->second.use);
    return it->second.mesh;
  }
  uses_.push_front(digest.hash);
  it->second = {mesh, std::max(kMinCachedMeshBytes, MeshBytes(*mesh)), uses_.begin()};
  held_ += it->second.bytes;
  Trim();
  return mesh;
}

void MeshSource::Trim() const {
  // The mesh just used stays even when it alone is over the size: its caller holds it anyway.
  while (held_ > cache_bytes_ && uses_.size() > 1) {
    const auto it = cached_.find(uses_.back());
    held_ -= it->second.bytes;
    cached_.erase(it);
    uses_.pop_back();
  }
}

void MeshSource::SetCacheBytes(int64_t bytes) {
  std::lock_guard<std::mutex> lock(mu_);
  cache_bytes_ = bytes;
  Trim();
}

int64_t MeshSource::cache_bytes() const {
  std::lock_guard<std::mutex> lock(mu_);
  return cache_bytes_;
}

int64_t MeshSource::loads() const {
  std::lock_guard<std::mutex> lock(mu_);
  return loads_;
}

int64_t MeshSource::cached_bytes() const {
  std::lock_guard<std::mutex> lock(mu_);
  return held_;
}

absl::StatusOr<std::shared_ptr<const MeshData>> MeshOf(const BakeInput& input, const Model& model) {
  if (const auto it = input.meshes.find(model.mesh.hash); it != input.meshes.end()) {
    return std::shared_ptr<const MeshData>(std::shared_ptr<const MeshData>(), &it->second);
  }
  if (input.mesh_source != nullptr && !model.mesh.empty()) {
    absl::StatusOr<std::shared_ptr<const MeshData>> mesh = input.mesh_source->Get(model.mesh);
    if (!mesh.ok()) {
      return absl::Status(mesh.status().code(),
                          absl::StrCat("model '", model.id, "' mesh '", model.name,
                                       "': ", mesh.status().message()));
    }
    return mesh;
  }
  return absl::NotFoundError(
      absl::StrCat("model '", model.id, "': mesh ", model.mesh.ToString(), " not found"));
}

}  // namespace cloudgi
