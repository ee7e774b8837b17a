#include "common/mesh_blob.h"

#include <cmath>
#include <cstring>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/byte_io.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {

constexpr char kMagic[8] = {'C', 'G', 'I', 'M', 'E', 'S', 'H', '\0'};
constexpr uint32_t kVersion = 1;
constexpr uint32_t kHasNormals = 1, kHasUv0 = 2, kHasUv1 = 4;

template <typename T>
void PutArray(ByteWriter& w, const std::vector<T>& v) {
  w.PutFloats(reinterpret_cast<const float*>(v.data()), v.size() * (sizeof(T) / sizeof(float)));
}

template <typename T>
absl::Status GetArray(ByteReader& r, uint32_t count, std::vector<T>& v) {
  v.resize(count);
  return r.GetFloats(reinterpret_cast<float*>(v.data()), count * (sizeof(T) / sizeof(float)));
}

}  // namespace

std::string EncodeMesh(const MeshData& mesh) {
  ByteWriter w;
  w.PutBytes(kMagic, sizeof(kMagic));
  w.PutU32(kVersion);
  w.PutU32(static_cast<uint32_t>(mesh.positions.size()));
  w.PutU32(static_cast<uint32_t>(mesh.indices.size()));
  w.PutU32(static_cast<uint32_t>(mesh.primitives.size()));
  uint32_t flags = (mesh.normals.empty() ? 0 : kHasNormals) | (mesh.uv0.empty() ? 0 : kHasUv0) |
                   (mesh.uv1.empty() ? 0 : kHasUv1);
  w.PutU32(flags);
  PutArray(w, mesh.positions);
  PutArray(w, mesh.normals);
  PutArray(w, mesh.uv0);
  PutArray(w, mesh.uv1);
  for (uint32_t i : mesh.indices) w.PutU32(i);
  for (const MeshPrimitiveRange& p : mesh.primitives) {
    w.PutU32(p.first_index);
    w.PutU32(p.index_count);
  }
  return std::move(w).Take();
}

absl::Status ValidateMesh(const MeshData& mesh, absl::string_view what) {
  const size_t n = mesh.positions.size();
  if (n == 0) return absl::InvalidArgumentError(absl::StrCat(what, ": no vertices"));
  auto check_attr = [&](size_t size, const char* name) -> absl::Status {
    if (size != 0 && size != n) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": ", name, " has ", size, " entries for ", n, " vertices"));
    }
    return absl::OkStatus();
  };
  RETURN_IF_ERROR(check_attr(mesh.normals.size(), "NORMAL"));
  RETURN_IF_ERROR(check_attr(mesh.uv0.size(), "TEXCOORD_0"));
  RETURN_IF_ERROR(check_attr(mesh.uv1.size(), "TEXCOORD_1"));
  if (mesh.indices.size() % 3 != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": index count ", mesh.indices.size(), " is not a multiple of 3"));
  }
  for (size_t i = 0; i < mesh.indices.size(); ++i) {
    if (mesh.indices[i] >= n) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": index ", i, " = ", mesh.indices[i],
                                                     " is out of range (", n, " vertices)"));
    }
  }
  for (size_t p = 0; p < mesh.primitives.size(); ++p) {
    const MeshPrimitiveRange& r = mesh.primitives[p];
    if (r.first_index % 3 != 0 || r.index_count % 3 != 0 ||
        uint64_t{r.first_index} + r.index_count > mesh.indices.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": primitive ", p, " has a bad index range [", r.first_index, ", +",
                       r.index_count, ") of ", mesh.indices.size()));
    }
  }
  auto finite = [](const float* f, size_t count) {
    for (size_t i = 0; i < count; ++i) {
      if (!std::isfinite(f[i])) return false;
    }
    return true;
  };
  if (!finite(&mesh.positions[0].x, n * 3) ||
      (!mesh.normals.empty() && !finite(&mesh.normals[0].x, n * 3)) ||
      (!mesh.uv0.empty() && !finite(&mesh.uv0[0].x, n * 2)) ||
      (!mesh.uv1.empty() && !finite(&mesh.uv1[0].x, n * 2))) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": non-finite vertex data"));
  }
  return absl::OkStatus();
}

absl::StatusOr<MeshData> DecodeMesh(absl::string_view bytes, absl::string_view what) {
  ByteReader r(bytes);
  char magic[8];
  if (!r.GetBytes(magic, sizeof(magic)).ok() || std::memcmp(magic, kMagic, sizeof(kMagic)) != 0) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": not a CloudGI mesh blob"));
  }
  uint32_t version = 0, nv = 0, ni = 0, np = 0, flags = 0;
  RETURN_IF_ERROR(r.GetU32(version));
  if (version != kVersion) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": unsupported mesh version ", version));
  }
  RETURN_IF_ERROR(r.GetU32(nv));
  RETURN_IF_ERROR(r.GetU32(ni));
  RETURN_IF_ERROR(r.GetU32(np));
  RETURN_IF_ERROR(r.GetU32(flags));
  if (nv > kMaxMeshVertices || ni > kMaxMeshIndices || np > kMaxMeshPrimitives) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": declares ", nv, " vertices, ", ni,
                                                   " indices, ", np, " primitives: over limits"));
  }
  // Check the declared size against the bytes before allocating anything.
  const uint64_t floats_per_vertex = 3 + ((flags & kHasNormals) ? 3 : 0) +
                                     ((flags & kHasUv0) ? 2 : 0) + ((flags & kHasUv1) ? 2 : 0);
  const uint64_t expected = 28 + 4 * (floats_per_vertex * nv + ni + 2ull * np);
  if (expected != bytes.size()) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": blob is ", bytes.size(),
                                                   " bytes, header implies ", expected));
  }
  MeshData mesh;
  RETURN_IF_ERROR(GetArray(r, nv, mesh.positions));
  if (flags & kHasNormals) RETURN_IF_ERROR(GetArray(r, nv, mesh.normals));
  if (flags & kHasUv0) RETURN_IF_ERROR(GetArray(r, nv, mesh.uv0));
  if (flags & kHasUv1) RETURN_IF_ERROR(GetArray(r, nv, mesh.uv1));
  mesh.indices.resize(ni);
  for (uint32_t& i : mesh.indices) RETURN_IF_ERROR(r.GetU32(i));
  mesh.primitives.resize(np);
  for (MeshPrimitiveRange& p : mesh.primitives) {
    RETURN_IF_ERROR(r.GetU32(p.first_index));
    RETURN_IF_ERROR(r.GetU32(p.index_count));
  }
  RETURN_IF_ERROR(ValidateMesh(mesh, what));
  return mesh;
}

}  // namespace cloudgi
