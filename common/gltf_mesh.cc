#include "common/gltf_mesh.h"

#include <glm/geometric.hpp>
#include <numeric>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/gltf_accessors.h"
#include "common/status_macros.h"

namespace cloudgi::gltf {
namespace {

// One primitive's geometry, with its own vertex numbering.
struct PrimitiveData {
  std::vector<glm::vec3> positions;
  std::vector<glm::vec3> normals;  // empty = the primitive has no NORMAL
  std::vector<glm::vec2> uv0;
  std::vector<glm::vec2> uv1;
  std::vector<uint32_t> indices;  // triangle list
};

const char* ModeName(int mode) {
  switch (mode) {
    case TINYGLTF_MODE_POINTS:
      return "POINTS";
    case TINYGLTF_MODE_LINE:
      return "LINES";
    case TINYGLTF_MODE_LINE_LOOP:
      return "LINE_LOOP";
    case TINYGLTF_MODE_LINE_STRIP:
      return "LINE_STRIP";
    case TINYGLTF_MODE_TRIANGLES:
      return "TRIANGLES";
    case TINYGLTF_MODE_TRIANGLE_STRIP:
      return "TRIANGLE_STRIP";
    case TINYGLTF_MODE_TRIANGLE_FAN:
      return "TRIANGLE_FAN";
    default:
      return "unknown";
  }
}

// Turns the primitive's vertex sequence into a triangle list with the glTF spec's winding
// (§3.7.2.1): strips alternate, fans pivot on the first vertex.
absl::StatusOr<std::vector<uint32_t>> Triangulate(int mode, const std::vector<uint32_t>& seq,
                                                  const std::string& label) {
  std::vector<uint32_t> tris;
  const size_t n = seq.size();
  if (mode == TINYGLTF_MODE_TRIANGLES) {
    if (n % 3 != 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(label, ": TRIANGLES with ", n, " vertices (not a multiple of 3)"));
    }
    return seq;
  }
  if (n < 3) return tris;
  tris.reserve((n - 2) * 3);
  for (size_t i = 0; i + 2 < n; ++i) {
    if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
      const size_t odd = i % 2;
      tris.insert(tris.end(), {seq[i], seq[i + 1 + odd], seq[i + 2 - odd]});
    } else {
      tris.insert(tris.end(), {seq[i + 1], seq[i + 2], seq[0]});
    }
  }
  return tris;
}

template <typename Vec>
absl::StatusOr<std::vector<Vec>> ReadVectors(const tinygltf::Model& model, int accessor, int type,
                                             const std::string& what) {
  ASSIGN_OR_RETURN(std::vector<float> flat, ReadFloatAccessor(model, accessor, type, what));
  constexpr int kN = Vec::length();
  std::vector<Vec> out(flat.size() / kN);
  for (size_t i = 0; i < out.size(); ++i) {
    for (int c = 0; c < kN; ++c) out[i][c] = flat[i * kN + c];
  }
  return out;
}

// Reads an optional attribute into `out` (left empty when absent); it must have one entry per
// vertex.
template <typename Vec>
absl::Status ReadAttribute(const tinygltf::Model& model, const tinygltf::Primitive& prim,
                           const char* name, int type, size_t vertex_count,
                           const std::string& label, std::vector<Vec>* out) {
  auto it = prim.attributes.find(name);
  if (it == prim.attributes.end()) return absl::OkStatus();
  const std::string what = absl::StrCat(label, " ", name);
  ASSIGN_OR_RETURN(*out, ReadVectors<Vec>(model, it->second, type, what));
  if (out->size() != vertex_count) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": ", out->size(), " entries for ", vertex_count, " POSITION vertices"));
  }
  return absl::OkStatus();
}

absl::StatusOr<PrimitiveData> ReadPrimitive(const tinygltf::Model& model,
                                            const tinygltf::Primitive& prim,
                                            const std::string& label) {
  // tinygltf stores an absent "mode" as TRIANGLES already; -1 only if built by hand.
  const int mode = prim.mode < 0 ? TINYGLTF_MODE_TRIANGLES : prim.mode;
  if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP &&
      mode != TINYGLTF_MODE_TRIANGLE_FAN) {
    return absl::InvalidArgumentError(
        absl::StrCat(label, ": mode ", ModeName(mode), " (", mode, ") is not a triangle mode"));
  }
  auto pos = prim.attributes.find("POSITION");
  if (pos == prim.attributes.end()) {
    return absl::InvalidArgumentError(absl::StrCat(label, ": no POSITION attribute"));
  }
  PrimitiveData p;
  ASSIGN_OR_RETURN(p.positions, ReadVectors<glm::vec3>(model, pos->second, TINYGLTF_TYPE_VEC3,
                                                       absl::StrCat(label, " POSITION")));
  const size_t n = p.positions.size();
  RETURN_IF_ERROR(ReadAttribute(model, prim, "NORMAL", TINYGLTF_TYPE_VEC3, n, label, &p.normals));
  RETURN_IF_ERROR(ReadAttribute(model, prim, "TEXCOORD_0", TINYGLTF_TYPE_VEC2, n, label, &p.uv0));
  RETURN_IF_ERROR(ReadAttribute(model, prim, "TEXCOORD_1", TINYGLTF_TYPE_VEC2, n, label, &p.uv1));
  std::vector<uint32_t> seq;
  if (prim.indices >= 0) {
    ASSIGN_OR_RETURN(seq, ReadIndexAccessor(model, prim.indices, absl::StrCat(label, " indices")));
    for (size_t i = 0; i < seq.size(); ++i) {
      if (seq[i] >= n) {
        return absl::InvalidArgumentError(absl::StrCat(label, ": index ", i, " = ", seq[i],
                                                       " is out of range (", n, " vertices)"));
      }
    }
  } else {
    seq.resize(n);  // non-indexed: vertices in order
    std::iota(seq.begin(), seq.end(), 0u);
  }
  ASSIGN_OR_RETURN(p.indices, Triangulate(mode, seq, label));
  return p;
}

// Area-weighted vertex normals (the cross product's length is twice the triangle's area).
std::vector<glm::vec3> VertexNormals(const PrimitiveData& p) {
  std::vector<glm::vec3> normals(p.positions.size(), glm::vec3(0.0f));
  for (size_t t = 0; t + 2 < p.indices.size(); t += 3) {
    const uint32_t a = p.indices[t], b = p.indices[t + 1], c = p.indices[t + 2];
    const glm::vec3 n =
        glm::cross(p.positions[b] - p.positions[a], p.positions[c] - p.positions[a]);
    normals[a] += n;
    normals[b] += n;
    normals[c] += n;
  }
  for (glm::vec3& n : normals) {
    const float len = glm::length(n);
    n = len > 0.0f ? n / len : glm::vec3(0.0f, 0.0f, 1.0f);
  }
  return normals;
}

template <typename Vec>
void AppendOrFill(const std::vector<Vec>& src, size_t count, bool mesh_has, std::vector<Vec>* dst) {
  if (!mesh_has) return;
  if (src.empty()) {
    dst->insert(dst->end(), count, Vec(0.0f));
  } else {
    dst->insert(dst->end(), src.begin(), src.end());
  }
}

}  // namespace

std::string MeshName(const tinygltf::Model& model, int mesh_index) {
  const std::string& name = model.meshes[mesh_index].name;
  return name.empty() ? absl::StrCat("mesh", mesh_index) : name;
}

absl::StatusOr<ImportedMesh> ImportMesh(const tinygltf::Model& model, int mesh_index,
                                        absl::string_view file) {
  const tinygltf::Mesh& gmesh = model.meshes[mesh_index];
  const std::string mesh_label = absl::StrCat(file, ": mesh '", MeshName(model, mesh_index), "'");
  if (gmesh.primitives.empty() || gmesh.primitives.size() > kMaxMeshPrimitives) {
    return absl::InvalidArgumentError(absl::StrCat(mesh_label, ": ", gmesh.primitives.size(),
                                                   " primitives (1 to ", kMaxMeshPrimitives,
                                                   " allowed)"));
  }
  ImportedMesh out;
  std::vector<PrimitiveData> prims;
  bool any_normals = false, any_uv0 = false, any_uv1 = false;
  uint64_t vertices = 0, indices = 0;
  for (size_t i = 0; i < gmesh.primitives.size(); ++i) {
    const std::string label = absl::StrCat(mesh_label, " primitive ", i);
    ASSIGN_OR_RETURN(PrimitiveData p, ReadPrimitive(model, gmesh.primitives[i], label));
    if (p.uv1.empty() && out.missing_lightmap_uv.empty()) {
      out.missing_lightmap_uv = absl::StrCat(
          label, " has no TEXCOORD_1 (lightmap UV); automatic UV generation is not available yet");
    }
    any_normals |= !p.normals.empty();
    any_uv0 |= !p.uv0.empty();
    any_uv1 |= !p.uv1.empty();
    vertices += p.positions.size();
    indices += p.indices.size();
    if (vertices > kMaxMeshVertices || indices > kMaxMeshIndices) {
      return absl::ResourceExhaustedError(absl::StrCat(mesh_label, ": more than ", kMaxMeshVertices,
                                                       " vertices or ", kMaxMeshIndices,
                                                       " triangle indices"));
    }
    prims.push_back(std::move(p));
  }
  MeshData& mesh = out.mesh;
  for (PrimitiveData& p : prims) {
    const uint32_t base = static_cast<uint32_t>(mesh.positions.size());
    const size_t n = p.positions.size();
    if (any_normals && p.normals.empty()) p.normals = VertexNormals(p);
    mesh.positions.insert(mesh.positions.end(), p.positions.begin(), p.positions.end());
    AppendOrFill(p.normals, n, any_normals, &mesh.normals);
    AppendOrFill(p.uv0, n, any_uv0, &mesh.uv0);
    AppendOrFill(p.uv1, n, any_uv1, &mesh.uv1);
    mesh.primitives.push_back(
        {static_cast<uint32_t>(mesh.indices.size()), static_cast<uint32_t>(p.indices.size())});
    for (uint32_t idx : p.indices) mesh.indices.push_back(base + idx);
  }
  RETURN_IF_ERROR(ValidateMesh(mesh, mesh_label));
  return out;
}

}  // namespace cloudgi::gltf
