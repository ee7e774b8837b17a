#include "examples/city/write_gltf.h"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <tuple>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "examples/gltf_buffer.h"

namespace cloudgi {
namespace {

using nlohmann::json;

// glTF enums.
constexpr int kFloat = 5126;
constexpr int kUnsignedInt = 5125;
constexpr int kArrayBuffer = 34962;
constexpr int kElementArrayBuffer = 34963;

// Floats go into the JSON as the doubles they convert to exactly, so the importer (which reads
// doubles and narrows them) gets every float back bit for bit.
json Array(const float* v, int n) {
  json a = json::array();
  for (int i = 0; i < n; ++i) a.push_back(static_cast<double>(v[i]));
  return a;
}

// The unit quaternion (x, y, z, w) turning -Z onto unit vector `d`, in double for accuracy:
// the half-way construction q = (1 + a.d, a x d), normalised; a half turn about +Y when d is
// (nearly) +Z, where the cross product vanishes.
std::vector<double> RotationFromMinusZ(const glm::vec3& direction) {
  const glm::dvec3 a(0.0, 0.0, -1.0), d = glm::normalize(glm::dvec3(direction));
  const double c = glm::dot(a, d);
  if (c < -1.0 + 1e-12) return {0.0, 1.0, 0.0, 0.0};
  const glm::dvec3 axis = glm::cross(a, d);
  const double w = 1.0 + c;
  const double len = std::sqrt(w * w + glm::dot(axis, axis));
  return {axis.x / len, axis.y / len, axis.z / len, w / len};
}

const char* LightTypeName(LightType type) {
  switch (type) {
    case LightType::kSpot:
      return "spot";
    case LightType::kDirectional:
      return "directional";
    case LightType::kPoint:
      break;
  }
  return "point";
}

class Writer {
 public:
  explicit Writer(const BakeInput& input) : in_(input) {}

  absl::Status Build(const std::string& bin_uri) {
    RETURN_IF_ERROR(Check());
    doc_["asset"] = {{"version", "2.0"}, {"generator", "CloudGI examples/city write_gltf"}};
    AddMaterials();
    json roots = json::array();
    for (const auto& [id, model] : in_.scene.models) {
      roots.push_back(nodes_.size());
      nodes_.push_back(ModelNode(model));
    }
    json lights = json::array();
    for (const auto& [id, light] : in_.scene.lights) {
      roots.push_back(nodes_.size());
      nodes_.push_back(LightNode(light, static_cast<int>(lights.size())));
      lights.push_back(LightJson(light));
    }
    const glm::vec3& sky = in_.scene.environment.sky_radiance;
    doc_["scene"] = 0;
    doc_["scenes"] = {{{"nodes", roots}, {"extras", {{"sky_radiance", Array(&sky[0], 3)}}}}};
    doc_["nodes"] = nodes_;
    if (!meshes_.empty()) {
      doc_["meshes"] = meshes_;
      doc_["accessors"] = buffer_.accessors();
      doc_["bufferViews"] = buffer_.views();
      doc_["buffers"] = {{{"byteLength", buffer_.bytes().size()}, {"uri", bin_uri}}};
    }
    std::vector<std::string> used;
    if (!lights.empty()) {
      doc_["extensions"]["KHR_lights_punctual"]["lights"] = lights;
      used.push_back("KHR_lights_punctual");
    }
    if (uses_emissive_strength_) used.push_back("KHR_materials_emissive_strength");
    if (!used.empty()) doc_["extensionsUsed"] = used;
    return absl::OkStatus();
  }

  const json& doc() const { return doc_; }
  const std::string& buffer() const { return buffer_.bytes(); }
  int meshes() const { return static_cast<int>(meshes_.size()); }
  int nodes() const { return static_cast<int>(nodes_.size()); }

 private:
  // Everything that would make the file unfaithful, before any of it is built.
  absl::Status Check() const {
    for (const auto& [id, model] : in_.scene.models) {
      const auto mesh = in_.meshes.find(model.mesh.hash);
      if (mesh == in_.meshes.end()) {
        return absl::InvalidArgumentError(absl::StrCat("write glTF: model '", id, "': mesh ",
                                                       model.mesh.ToString(),
                                                       " is not among the input's meshes"));
      }
      RETURN_IF_ERROR(ValidateMesh(mesh->second, absl::StrCat("write glTF: model '", id, "'")));
      if (!model.material_ids.empty() &&
          model.material_ids.size() != mesh->second.primitives.size()) {
        return absl::InvalidArgumentError(
            absl::StrCat("write glTF: model '", id, "' has ", model.material_ids.size(),
                         " material ids for ", mesh->second.primitives.size(), " primitives"));
      }
      for (const MeshPrimitiveRange& p : mesh->second.primitives) {
        if (p.index_count == 0) {
          return absl::InvalidArgumentError(absl::StrCat(
              "write glTF: model '", id, "' has an empty primitive (glTF needs triangles)"));
        }
      }
      for (const std::string& m : model.material_ids) {
        if (!m.empty() && in_.scene.materials.count(m) == 0) {
          return absl::InvalidArgumentError(
              absl::StrCat("write glTF: model '", id, "' uses missing material '", m, "'"));
        }
      }
    }
    for (const auto& [id, m] : in_.scene.materials) {
      if (!m.base_color_texture.empty() || !m.emissive_texture.empty()) {
        return absl::InvalidArgumentError(absl::StrCat(
            "write glTF: material '", id,
            "' has a texture; only colour factors can be written (textures are not kept "
            "encoded in a BakeInput)"));
      }
    }
    for (const auto& [id, light] : in_.scene.lights) {
      if (in_.scene.models.count(id) != 0) {
        return absl::InvalidArgumentError(
            absl::StrCat("write glTF: '", id,
                         "' is both a model and a light id; glTF node names must be unique for "
                         "the importer to keep both ids"));
      }
    }
    return absl::OkStatus();
  }

  void AddMaterials() {
    json materials = json::array();
    for (const auto& [id, m] : in_.scene.materials) {
      json j = {{"name", id},
                {"pbrMetallicRoughness",
                 {{"baseColorFactor", Array(&m.base_color_factor[0], 4)},
                  {"metallicFactor", 0.0},
                  {"roughnessFactor", 1.0}}}};
      if (m.emissive_factor != glm::vec3(0.0f)) {
        j["emissiveFactor"] = Array(&m.emissive_factor[0], 3);
      }
      if (m.emissive_strength != 1.0f) {
        j["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"] =
            static_cast<double>(m.emissive_strength);
        uses_emissive_strength_ = true;
      }
      if (m.alpha_mode == AlphaMode::kMask) {
        j["alphaMode"] = "MASK";
        j["alphaCutoff"] = static_cast<double>(m.alpha_cutoff);
      } else if (m.alpha_mode == AlphaMode::kBlend) {
        j["alphaMode"] = "BLEND";
      }
      if (m.double_sided) j["doubleSided"] = true;
      material_index_[id] = static_cast<int>(materials.size());
      materials.push_back(std::move(j));
    }
    if (!materials.empty()) doc_["materials"] = std::move(materials);
  }

  // One glTF primitive per range, over the vertices [lo, hi] its indices use: for meshes whose
  // primitives own consecutive vertex ranges (MakeMesh's), the importer's concatenation
  // rebuilds the same MeshData.
  json Primitive(const MeshData& mesh, const MeshPrimitiveRange& range, const std::string& mat) {
    const uint32_t* idx = mesh.indices.data() + range.first_index;
    const uint32_t lo = *std::min_element(idx, idx + range.index_count);
    const uint32_t hi = *std::max_element(idx, idx + range.index_count);
    const size_t n = hi - lo + 1;
    json attributes;
    const int pos = buffer_.AddAccessor(&mesh.positions[lo], n, 12, "VEC3", kFloat, kArrayBuffer);
    glm::vec3 pmin = mesh.positions[lo], pmax = mesh.positions[lo];
    for (size_t v = lo; v <= hi; ++v) {
      pmin = glm::min(pmin, mesh.positions[v]);
      pmax = glm::max(pmax, mesh.positions[v]);
    }
    buffer_.accessor(pos)["min"] = Array(&pmin[0], 3);
    buffer_.accessor(pos)["max"] = Array(&pmax[0], 3);
    attributes["POSITION"] = pos;
    if (!mesh.normals.empty()) {
      attributes["NORMAL"] =
          buffer_.AddAccessor(&mesh.normals[lo], n, 12, "VEC3", kFloat, kArrayBuffer);
    }
    if (!mesh.uv0.empty()) {
      attributes["TEXCOORD_0"] =
          buffer_.AddAccessor(&mesh.uv0[lo], n, 8, "VEC2", kFloat, kArrayBuffer);
    }
    if (!mesh.uv1.empty()) {
      attributes["TEXCOORD_1"] =
          buffer_.AddAccessor(&mesh.uv1[lo], n, 8, "VEC2", kFloat, kArrayBuffer);
    }
    std::vector<uint32_t> local(idx, idx + range.index_count);
    for (uint32_t& i : local) i -= lo;
    json p = {{"attributes", attributes},
              {"indices", buffer_.AddAccessor(local.data(), local.size(), 4, "SCALAR", kUnsignedInt,
                                              kElementArrayBuffer)},
              {"mode", 4}};
    if (!mat.empty()) p["material"] = material_index_.at(mat);
    return p;
  }

  int MeshIndex(const Model& model) {
    auto key = std::make_tuple(model.mesh.hash, model.name, model.material_ids);
    auto it = mesh_index_.find(key);
    if (it != mesh_index_.end()) return it->second;
    const MeshData& mesh = in_.meshes.at(model.mesh.hash);
    json primitives = json::array();
    for (size_t k = 0; k < mesh.primitives.size(); ++k) {
      const std::string mat = k < model.material_ids.size() ? model.material_ids[k] : "";
      primitives.push_back(Primitive(mesh, mesh.primitives[k], mat));
    }
    meshes_.push_back({{"name", model.name}, {"primitives", std::move(primitives)}});
    const int index = static_cast<int>(meshes_.size()) - 1;
    mesh_index_.emplace(std::move(key), index);
    return index;
  }

  json ModelNode(const Model& model) {
    json node = {{"name", model.id},
                 {"mesh", MeshIndex(model)},
                 {"matrix", Array(&model.world[0][0], 16)}};  // glm is column-major, as glTF
    json extras = json::object();
    if (model.lightmap_size > 0) extras["lightmap_size"] = model.lightmap_size;
    if (model.texel_density > 0) extras["texel_density"] = static_cast<double>(model.texel_density);
    if (!model.casts_shadows) extras["casts_shadows"] = false;
    if (!model.receives_gi) extras["receives_gi"] = false;
    if (!extras.empty()) node["extras"] = std::move(extras);
    return node;
  }

  static json LightNode(const Light& light, int index) {
    json node = {{"name", light.id},
                 {"translation", Array(&light.position[0], 3)},
                 {"extensions", {{"KHR_lights_punctual", {{"light", index}}}}}};
    // A point light has no direction, but Light keeps one: write it too so it comes back.
    const glm::vec3 d = light.direction;
    if (glm::length(d) > 0.0f && d != glm::vec3(0.0f, 0.0f, -1.0f)) {
      node["rotation"] = RotationFromMinusZ(d);
    }
    return node;
  }

  static json LightJson(const Light& light) {
    json j = {{"name", light.id},
              {"type", LightTypeName(light.type)},
              {"color", Array(&light.color[0], 3)},
              {"intensity", static_cast<double>(light.intensity)},
              {"extras",
               {{"source_size", static_cast<double>(light.source_size)},
                {"casts_shadows", light.casts_shadows}}}};
    if (light.range > 0.0f) j["range"] = static_cast<double>(light.range);  // glTF: > 0 or absent
    if (light.type == LightType::kSpot) {
      j["spot"] = {{"innerConeAngle", static_cast<double>(light.inner_cone_angle)},
                   {"outerConeAngle", static_cast<double>(light.outer_cone_angle)}};
    }
    return j;
  }

  const BakeInput& in_;
  json doc_;
  json nodes_ = json::array(), meshes_ = json::array();
  GltfBuffer buffer_;
  std::map<std::string, int> material_index_;
  std::map<std::tuple<std::string, std::string, std::vector<std::string>>, int> mesh_index_;
  bool uses_emissive_strength_ = false;
};

absl::StatusOr<int64_t> WriteFile(const std::filesystem::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) {
    return absl::InternalError(
        absl::StrCat("write glTF: cannot write '", path.string(), "': ", std::strerror(errno)));
  }
  return static_cast<int64_t>(bytes.size());
}

}  // namespace

absl::StatusOr<GltfWriteResult> WriteGltf(const BakeInput& input, const std::string& gltf_path) {
  const std::filesystem::path gltf(gltf_path);
  std::filesystem::path bin = gltf;
  bin.replace_extension(".bin");
  if (gltf.filename().empty() || bin == gltf) {
    return absl::InvalidArgumentError(
        absl::StrCat("write glTF: '", gltf_path, "' needs a file name ending in .gltf"));
  }
  Writer writer(input);
  RETURN_IF_ERROR(writer.Build(bin.filename().string()));
  GltfWriteResult result;
  result.gltf_path = gltf.string();
  result.bin_path = bin.string();
  result.nodes = writer.nodes();
  result.meshes = writer.meshes();
  if (writer.meshes() > 0) {
    ASSIGN_OR_RETURN(result.bin_bytes, WriteFile(bin, writer.buffer()));
  }
  ASSIGN_OR_RETURN(result.gltf_bytes, WriteFile(gltf, writer.doc().dump() + "\n"));
  return result;
}

}  // namespace cloudgi
