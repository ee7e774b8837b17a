// glTF -> scene structs + blobs. The pieces: gltf_load (tinygltf with confined file access and
// encoded images), gltf_accessors (bounds-checked accessor reads), gltf_mesh (primitives ->
// MeshData), gltf_materials; this file walks the node hierarchy and adds models, lights and
// cameras.
#include "common/gltf_import.h"

#include <cmath>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <set>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/gltf_load.h"
#include "common/gltf_materials.h"
#include "common/gltf_mesh.h"
#include "common/gltf_values.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {

// Sun: the sun's angular diameter seen from the earth, 0.53 degrees, in radians.
constexpr float kDefaultSunAngularDiameter = 0.53f * 3.14159265358979f / 180.0f;
constexpr double kHalfPi = 1.5707963267948966;

bool Finite(const std::vector<double>& v) {
  for (double d : v) {
    if (!std::isfinite(d)) return false;
  }
  return true;
}

// Node -> parent transform: `matrix` (column-major) or T * R * S.
absl::StatusOr<glm::mat4> LocalMatrix(const tinygltf::Node& node, const std::string& what) {
  if (!Finite(node.matrix) || !Finite(node.translation) || !Finite(node.rotation) ||
      !Finite(node.scale)) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": non-finite transform"));
  }
  if (!node.matrix.empty()) {
    if (node.matrix.size() != 16) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": matrix has ", node.matrix.size(), " elements, expected 16"));
    }
    glm::dmat4 m = glm::make_mat4(node.matrix.data());
    return glm::mat4(m);
  }
  glm::dvec3 t(0.0), s(1.0);
  glm::dquat r(1.0, 0.0, 0.0, 0.0);
  if (!node.translation.empty()) {
    if (node.translation.size() != 3) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": translation needs 3 elements"));
    }
    t = glm::make_vec3(node.translation.data());
  }
  if (!node.rotation.empty()) {
    if (node.rotation.size() != 4) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": rotation needs 4 elements"));
    }
    // glTF stores x, y, z, w; glm's constructor takes w first.
    r = glm::dquat(node.rotation[3], node.rotation[0], node.rotation[1], node.rotation[2]);
    if (glm::length(r) < 1e-6) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": rotation quaternion is zero"));
    }
    r = glm::normalize(r);  // authored quaternions are often a little off unit length
  }
  if (!node.scale.empty()) {
    if (node.scale.size() != 3) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": scale needs 3 elements"));
    }
    s = glm::make_vec3(node.scale.data());
  }
  glm::dmat4 m =
      glm::translate(glm::dmat4(1.0), t) * glm::mat4_cast(r) * glm::scale(glm::dmat4(1.0), s);
  return glm::mat4(m);
}

class Importer {
 public:
  Importer(std::string file, const gltf::LoadedModel& loaded, const ImportOptions& options)
      : file_(std::move(file)), loaded_(loaded), model_(loaded.model), options_(options) {}

  absl::StatusOr<ImportedScene> Run() {
    material_ids_ = gltf::MaterialIds(model_);
    ASSIGN_OR_RETURN(std::vector<int> roots, RootNodes());
    RETURN_IF_ERROR(Traverse(roots));
    if (options_.require_lightmap_uv && !first_missing_uv_.empty()) {
      return absl::InvalidArgumentError(first_missing_uv_);
    }
    return std::move(out_);
  }

 private:
  struct PendingNode {
    int index;
    glm::mat4 parent_world;
    std::string parent_path;
  };

  // The default scene's roots, else scene 0's, else every node that is nobody's child.
  absl::StatusOr<std::vector<int>> RootNodes() {
    int scene = model_.defaultScene;
    if (scene >= 0 && static_cast<size_t>(scene) >= model_.scenes.size()) {
      return absl::InvalidArgumentError(absl::StrCat(
          file_, ": default scene ", scene, " does not exist (", model_.scenes.size(), " scenes)"));
    }
    if (scene < 0 && !model_.scenes.empty()) scene = 0;
    if (scene >= 0) {
      const tinygltf::Scene& s = model_.scenes[scene];
      const std::string what = absl::StrCat(file_, ": scene ", scene, " extras");
      ASSIGN_OR_RETURN(std::optional<glm::vec3> sky,
                       gltf::OptionalVec3(s.extras, "sky_radiance", what));
      if (sky.has_value()) {
        if (sky->x < 0.0f || sky->y < 0.0f || sky->z < 0.0f) {
          return absl::InvalidArgumentError(absl::StrCat(what, ": sky_radiance is negative"));
        }
        out_.scene.environment.sky_radiance = *sky;
      }
      return s.nodes;
    }
    std::vector<bool> is_child(model_.nodes.size(), false);
    for (const tinygltf::Node& n : model_.nodes) {
      for (int c : n.children) {
        if (c >= 0 && static_cast<size_t>(c) < is_child.size()) is_child[c] = true;
      }
    }
    std::vector<int> roots;
    for (size_t i = 0; i < model_.nodes.size(); ++i) {
      if (!is_child[i]) roots.push_back(static_cast<int>(i));
    }
    return roots;
  }

  // Depth-first, children in order, with an explicit stack (files may nest deeply).
  absl::Status Traverse(const std::vector<int>& roots) {
    std::vector<bool> visited(model_.nodes.size(), false);
    std::vector<PendingNode> stack;
    for (auto it = roots.rbegin(); it != roots.rend(); ++it) {
      stack.push_back({*it, glm::mat4(1.0f), ""});
    }
    while (!stack.empty()) {
      PendingNode p = std::move(stack.back());
      stack.pop_back();
      if (p.index < 0 || static_cast<size_t>(p.index) >= model_.nodes.size()) {
        return absl::InvalidArgumentError(absl::StrCat(
            file_, ": node ", p.index, " does not exist (under '", p.parent_path, "')"));
      }
      if (visited[p.index]) {
        return absl::InvalidArgumentError(
            absl::StrCat(file_, ": node ", p.index, " is reached twice (a cycle or two parents)"));
      }
      visited[p.index] = true;
      const tinygltf::Node& node = model_.nodes[p.index];
      const std::string name = node.name.empty() ? absl::StrCat("node", p.index) : node.name;
      const std::string path = gltf::MakeUnique(
          p.parent_path.empty() ? name : absl::StrCat(p.parent_path, "/", name), &used_paths_);
      const std::string what = absl::StrCat(file_, ": node ", p.index, " '", path, "'");
      ASSIGN_OR_RETURN(glm::mat4 local, LocalMatrix(node, what));
      const glm::mat4 world = p.parent_world * local;
      RETURN_IF_ERROR(AddNodeContents(node, world, path, what));
      for (auto it = node.children.rbegin(); it != node.children.rend(); ++it) {
        stack.push_back({*it, world, path});
      }
    }
    return absl::OkStatus();
  }

  absl::Status AddNodeContents(const tinygltf::Node& node, const glm::mat4& world,
                               const std::string& path, const std::string& what) {
    if (node.mesh >= 0) RETURN_IF_ERROR(AddModel(node, world, path, what));
    if (node.camera >= 0) RETURN_IF_ERROR(AddCamera(node.camera, world, path, what));
    const tinygltf::Value& lights = gltf::Extension(node.extensions, "KHR_lights_punctual");
    if (lights.IsObject()) RETURN_IF_ERROR(AddLight(lights, world, path, what));
    return absl::OkStatus();
  }

  absl::StatusOr<Digest> MeshBlob(int mesh_index, const std::string& what) {
    if (static_cast<size_t>(mesh_index) >= model_.meshes.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": mesh ", mesh_index, " does not exist"));
    }
    auto cached = mesh_digests_.find(mesh_index);
    if (cached != mesh_digests_.end()) return cached->second;
    ASSIGN_OR_RETURN(gltf::ImportedMesh imported, gltf::ImportMesh(model_, mesh_index, file_));
    if (first_missing_uv_.empty()) first_missing_uv_ = imported.missing_lightmap_uv;
    std::string blob = EncodeMesh(imported.mesh);
    Digest digest = DigestOf(blob);
    out_.blobs.emplace(digest.hash, std::move(blob));
    out_.meshes.emplace(digest.hash, std::move(imported.mesh));
    mesh_digests_.emplace(mesh_index, digest);
    return digest;
  }

  absl::Status AddModel(const tinygltf::Node& node, const glm::mat4& world, const std::string& path,
                        const std::string& what) {
    Model m;
    m.id = path;
    ASSIGN_OR_RETURN(m.mesh, MeshBlob(node.mesh, what));  // validates node.mesh
    m.name = gltf::MeshName(model_, node.mesh);
    m.world = world;
    for (const tinygltf::Primitive& prim : model_.meshes[node.mesh].primitives) {
      m.material_ids.push_back("");
      if (prim.material < 0) continue;  // the default material
      RETURN_IF_ERROR(UseMaterial(prim.material, what));
      m.material_ids.back() = material_ids_[prim.material];
    }
    RETURN_IF_ERROR(ReadModelExtras(node.extras, what + " extras", &m));
    out_.scene.models.emplace(m.id, std::move(m));
    return absl::OkStatus();
  }

  absl::Status UseMaterial(int index, const std::string& what) {
    if (static_cast<size_t>(index) >= model_.materials.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": material ", index, " does not exist"));
    }
    const std::string& id = material_ids_[index];
    if (out_.scene.materials.count(id) != 0) return absl::OkStatus();
    ASSIGN_OR_RETURN(Material mat, gltf::ImportMaterial(loaded_, index, id, file_, &out_.blobs));
    out_.scene.materials.emplace(id, std::move(mat));
    return absl::OkStatus();
  }

  static absl::Status ReadModelExtras(const tinygltf::Value& extras, const std::string& what,
                                      Model* m) {
    ASSIGN_OR_RETURN(std::optional<double> size,
                     gltf::OptionalNumber(extras, "lightmap_size", what));
    if (size.has_value()) {
      if (*size != std::floor(*size) || *size < 1 || *size > BakeSettings::kMaxSizeLimit) {
        return absl::InvalidArgumentError(absl::StrCat(what, ": lightmap_size ", *size,
                                                       " must be an integer in [1, ",
                                                       BakeSettings::kMaxSizeLimit, "]"));
      }
      m->lightmap_size = static_cast<int>(*size);
    }
    ASSIGN_OR_RETURN(std::optional<double> density,
                     gltf::OptionalNumber(extras, "texel_density", what));
    if (density.has_value()) {
      if (*density <= 0.0) {
        return absl::InvalidArgumentError(
            absl::StrCat(what, ": texel_density ", *density, " must be positive (texels/m)"));
      }
      m->texel_density = static_cast<float>(*density);
    }
    ASSIGN_OR_RETURN(std::optional<bool> casts, gltf::OptionalBool(extras, "casts_shadows", what));
    if (casts.has_value()) m->casts_shadows = *casts;
    ASSIGN_OR_RETURN(std::optional<bool> gi, gltf::OptionalBool(extras, "receives_gi", what));
    if (gi.has_value()) m->receives_gi = *gi;
    return absl::OkStatus();
  }

  absl::Status AddCamera(int index, const glm::mat4& world, const std::string& path,
                         const std::string& what) {
    if (static_cast<size_t>(index) >= model_.cameras.size()) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": camera ", index, " does not exist"));
    }
    const tinygltf::Camera& c = model_.cameras[index];
    ImportedCamera cam;
    cam.node = path;
    cam.world = world;
    const std::string cw = absl::StrCat(what, " camera ", index);
    if (c.type == "perspective") {
      const tinygltf::PerspectiveCamera& p = c.perspective;
      if (!(p.yfov > 0.0 && p.yfov < 3.14159) || !(p.znear > 0.0) || !(p.aspectRatio >= 0.0) ||
          !(p.zfar == 0.0 || p.zfar > p.znear)) {
        return absl::InvalidArgumentError(absl::StrCat(cw, ": invalid perspective parameters"));
      }
      cam.yfov = static_cast<float>(p.yfov);
      cam.aspect = static_cast<float>(p.aspectRatio);
      cam.znear = static_cast<float>(p.znear);
      if (p.zfar > 0.0) cam.zfar = static_cast<float>(p.zfar);  // 0 = infinite: keep default
    } else if (c.type == "orthographic") {
      const tinygltf::OrthographicCamera& o = c.orthographic;
      if (!std::isfinite(o.xmag) || !std::isfinite(o.ymag) || o.xmag == 0.0 || o.ymag == 0.0 ||
          !(o.znear >= 0.0) || !(o.zfar > o.znear)) {
        return absl::InvalidArgumentError(absl::StrCat(cw, ": invalid orthographic parameters"));
      }
      cam.perspective = false;
      cam.xmag = static_cast<float>(std::abs(o.xmag));
      cam.ymag = static_cast<float>(std::abs(o.ymag));
      cam.znear = static_cast<float>(o.znear);
      cam.zfar = static_cast<float>(o.zfar);
    } else {
      return absl::InvalidArgumentError(absl::StrCat(cw, ": unknown type '", c.type, "'"));
    }
    out_.cameras.push_back(std::move(cam));
    return absl::OkStatus();
  }

  absl::Status AddLight(const tinygltf::Value& ext, const glm::mat4& world, const std::string& path,
                        const std::string& what);

  std::string file_;
  const gltf::LoadedModel& loaded_;
  const tinygltf::Model& model_;
  ImportOptions options_;
  ImportedScene out_;
  std::vector<std::string> material_ids_;
  std::map<int, Digest> mesh_digests_;
  std::string first_missing_uv_;  // error text for the first primitive without TEXCOORD_1
  std::set<std::string> used_paths_;
};

absl::Status Importer::AddLight(const tinygltf::Value& ext, const glm::mat4& world,
                                const std::string& path, const std::string& what) {
  const tinygltf::Value& index_value = ext.Get("light");
  const int index = index_value.IsInt() ? index_value.GetNumberAsInt() : -1;
  if (index < 0 || static_cast<size_t>(index) >= model_.lights.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": KHR_lights_punctual refers to a missing light"));
  }
  const tinygltf::Light& gl = model_.lights[index];
  const std::string lw =
      absl::StrCat(what, " light ", index, gl.name.empty() ? "" : absl::StrCat(" '", gl.name, "'"));
  Light l;
  l.id = path;
  if (gl.type == "point") {
    l.type = LightType::kPoint;
  } else if (gl.type == "spot") {
    l.type = LightType::kSpot;
  } else if (gl.type == "directional") {
    l.type = LightType::kDirectional;
    l.source_size = kDefaultSunAngularDiameter;
  } else {
    return absl::InvalidArgumentError(absl::StrCat(lw, ": unknown type '", gl.type, "'"));
  }
  if (!gl.color.empty()) {
    if (gl.color.size() != 3 || !Finite(gl.color) || gl.color[0] < 0 || gl.color[1] < 0 ||
        gl.color[2] < 0) {
      return absl::InvalidArgumentError(absl::StrCat(lw, ": color must be 3 non-negative numbers"));
    }
    l.color = glm::vec3(gl.color[0], gl.color[1], gl.color[2]);
  }
  if (!std::isfinite(gl.intensity) || gl.intensity < 0.0) {
    return absl::InvalidArgumentError(
        absl::StrCat(lw, ": intensity ", gl.intensity, " must be a non-negative number"));
  }
  l.intensity = static_cast<float>(gl.intensity);
  if (!std::isfinite(gl.range) || gl.range < 0.0) {
    return absl::InvalidArgumentError(absl::StrCat(lw, ": range ", gl.range, " is negative"));
  }
  l.range = static_cast<float>(gl.range);
  if (l.type == LightType::kSpot) {
    const double inner = gl.spot.innerConeAngle, outer = gl.spot.outerConeAngle;
    if (!(inner >= 0.0 && inner < outer && outer <= kHalfPi)) {
      return absl::InvalidArgumentError(
          absl::StrCat(lw, ": spot cone angles need 0 <= inner < outer <= pi/2 (inner ", inner,
                       ", outer ", outer, ")"));
    }
    l.inner_cone_angle = static_cast<float>(inner);
    l.outer_cone_angle = static_cast<float>(outer);
  }
  ASSIGN_OR_RETURN(std::optional<double> size,
                   gltf::OptionalNumber(gl.extras, "source_size", lw + " extras"));
  if (size.has_value()) {
    if (*size < 0.0) {
      return absl::InvalidArgumentError(absl::StrCat(lw, ": source_size ", *size, " is negative"));
    }
    l.source_size = static_cast<float>(*size);
  }
  ASSIGN_OR_RETURN(std::optional<bool> casts,
                   gltf::OptionalBool(gl.extras, "casts_shadows", lw + " extras"));
  if (casts.has_value()) l.casts_shadows = *casts;
  // Lights sit at the node's origin and shine down its -Z axis.
  l.position = glm::vec3(world[3]);
  const glm::vec3 dir = glm::mat3(world) * glm::vec3(0.0f, 0.0f, -1.0f);
  if (!(glm::length(dir) > 1e-12f)) {
    return absl::InvalidArgumentError(absl::StrCat(lw, ": the node's transform is degenerate"));
  }
  l.direction = glm::normalize(dir);
  out_.scene.lights.emplace(l.id, std::move(l));
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<ImportedScene> ImportGltf(const std::string& path, const ImportOptions& options) {
  ASSIGN_OR_RETURN(gltf::LoadedModel loaded, gltf::LoadModel(path));
  Importer importer(path, loaded, options);
  return importer.Run();
}

}  // namespace cloudgi
