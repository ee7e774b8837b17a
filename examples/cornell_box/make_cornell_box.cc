// Writes cornell_box.gltf: a 2 m Cornell box (5 walls, a short and a tall box, one point light
// under the ceiling, a camera at the open side) with non-overlapping TEXCOORD_1 lightmap UVs.
// The buffer is a base64 data URI, so the file is self-contained.
//
// Usage: make_cornell_box [output.gltf]   (default: cornell_box.gltf)
//
// Room (metres, glTF axes, +Y up): x in [-1, 1], y in [0, 2], z in [-1, 1]; the open side faces
// +Z, where the camera stands.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/strings/escaping.h"
#include "examples/gltf_buffer.h"

namespace {

using nlohmann::json;

// Lightmap size written into every model's node extras; the UV padding below is chosen for it.
constexpr int kLightmapSize = 64;
// Wall quads use UV [kWallMargin, 1 - kWallMargin].
constexpr float kWallMargin = 0.02f;
// Box faces sit in a 3x2 grid of cells, each inset by this much: 2.56 texels at kLightmapSize.
constexpr float kCellPadding = 0.04f;

struct MeshBuilder {
  std::vector<glm::vec3> positions, normals;
  std::vector<glm::vec2> uv1;
  std::vector<uint16_t> indices;

  // A rectangle origin + s*eu + t*ev (s, t in [0, 1]) facing cross(eu, ev), mapped to the UV
  // rectangle [uv_lo, uv_hi]; two counter-clockwise triangles seen from the facing side.
  void AddQuad(glm::vec3 origin, glm::vec3 eu, glm::vec3 ev, glm::vec2 uv_lo, glm::vec2 uv_hi) {
    const uint16_t base = static_cast<uint16_t>(positions.size());
    const glm::vec3 n = glm::normalize(glm::cross(eu, ev));
    const glm::vec2 st[4] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    for (const glm::vec2& c : st) {
      positions.push_back(origin + c.x * eu + c.y * ev);
      normals.push_back(n);
      uv1.push_back(uv_lo + c * (uv_hi - uv_lo));
    }
    for (int i : {0, 1, 2, 0, 2, 3}) indices.push_back(static_cast<uint16_t>(base + i));
  }
};

// A box centred at the origin with outward faces; face k goes to cell (k % 3, k / 3).
MeshBuilder Box(glm::vec3 size) {
  // Each face: outward axis n and tangents a, b with cross(a, b) = n.
  const glm::vec3 X(1, 0, 0), Y(0, 1, 0), Z(0, 0, 1);
  const glm::vec3 faces[6][3] = {{X, Y, Z},  {-X, Z, Y}, {Y, Z, X},
                                 {-Y, X, Z}, {Z, X, Y},  {-Z, Y, X}};
  MeshBuilder m;
  for (int k = 0; k < 6; ++k) {
    const glm::vec3 n = faces[k][0], a = faces[k][1], b = faces[k][2];
    const glm::vec3 ea = a * glm::dot(glm::abs(a), size), eb = b * glm::dot(glm::abs(b), size);
    const glm::vec3 origin = n * (0.5f * glm::dot(glm::abs(n), size)) - 0.5f * ea - 0.5f * eb;
    const glm::vec2 cell(static_cast<float>(k % 3) / 3.0f, static_cast<float>(k / 3) / 2.0f);
    const glm::vec2 cell_size(1.0f / 3.0f, 0.5f);
    m.AddQuad(origin, ea, eb, cell + kCellPadding, cell + cell_size - kCellPadding);
  }
  return m;
}

MeshBuilder Wall(glm::vec3 origin, glm::vec3 eu, glm::vec3 ev) {
  MeshBuilder m;
  m.AddQuad(origin, eu, ev, glm::vec2(kWallMargin), glm::vec2(1.0f - kWallMargin));
  return m;
}

class GltfWriter {
 public:
  // Adds a mesh (POSITION, NORMAL, TEXCOORD_1, uint16 indices) with one primitive.
  int AddMesh(const std::string& name, const MeshBuilder& m, int material) {
    const int pos =
        buffer_.AddAccessor(m.positions.data(), m.positions.size(), 12, "VEC3", 5126, 34962);
    glm::vec3 lo(1e30f), hi(-1e30f);
    for (const glm::vec3& p : m.positions) {
      lo = glm::min(lo, p);
      hi = glm::max(hi, p);
    }
    buffer_.accessor(pos)["min"] = {lo.x, lo.y, lo.z};
    buffer_.accessor(pos)["max"] = {hi.x, hi.y, hi.z};
    const int nrm =
        buffer_.AddAccessor(m.normals.data(), m.normals.size(), 12, "VEC3", 5126, 34962);
    const int uv = buffer_.AddAccessor(m.uv1.data(), m.uv1.size(), 8, "VEC2", 5126, 34962);
    const int idx =
        buffer_.AddAccessor(m.indices.data(), m.indices.size(), 2, "SCALAR", 5123, 34963);
    meshes_.push_back({{"name", name},
                       {"primitives",
                        {{{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}, {"TEXCOORD_1", uv}}},
                          {"indices", idx},
                          {"material", material}}}}});
    return static_cast<int>(meshes_.size()) - 1;
  }

  json Finish(json doc) {
    doc["accessors"] = buffer_.accessors();
    doc["bufferViews"] = buffer_.views();
    doc["meshes"] = meshes_;
    doc["buffers"] = {
        {{"byteLength", buffer_.bytes().size()},
         {"uri", "data:application/octet-stream;base64," + absl::Base64Escape(buffer_.bytes())}}};
    return doc;
  }

 private:
  cloudgi::GltfBuffer buffer_;
  json meshes_ = json::array();
};

json Material(const std::string& name, double r, double g, double b) {
  return {
      {"name", name},
      {"pbrMetallicRoughness",
       {{"baseColorFactor", {r, g, b, 1.0}}, {"metallicFactor", 0.0}, {"roughnessFactor", 1.0}}}};
}

// A quaternion (x, y, z, w) for `degrees` about +Y.
json RotationY(double degrees) {
  const double half = degrees * 3.14159265358979 / 360.0;
  return {0.0, std::sin(half), 0.0, std::cos(half)};
}

json BuildScene() {
  GltfWriter w;
  json nodes = json::array();
  const json extras = {{"lightmap_size", kLightmapSize}};
  auto add_node = [&](json node) {
    nodes.push_back(std::move(node));
    return static_cast<int>(nodes.size()) - 1;
  };
  enum { kWhite, kRed, kGreen };
  // Walls: cross(eu, ev) points into the room.
  struct WallSpec {
    const char* name;
    glm::vec3 origin, eu, ev;
    int material;
  };
  const WallSpec walls[] = {
      {"floor", {-1, 0, -1}, {0, 0, 2}, {2, 0, 0}, kWhite},
      {"ceiling", {-1, 2, -1}, {2, 0, 0}, {0, 0, 2}, kWhite},
      {"back_wall", {-1, 0, -1}, {2, 0, 0}, {0, 2, 0}, kWhite},
      {"left_wall", {-1, 0, -1}, {0, 2, 0}, {0, 0, 2}, kRed},
      {"right_wall", {1, 0, -1}, {0, 0, 2}, {0, 2, 0}, kGreen},
  };
  std::vector<int> roots;
  for (const WallSpec& s : walls) {
    const int mesh = w.AddMesh(s.name, Wall(s.origin, s.eu, s.ev), s.material);
    roots.push_back(add_node({{"name", s.name}, {"mesh", mesh}, {"extras", extras}}));
  }
  const int short_mesh = w.AddMesh("short_box", Box({0.55f, 0.55f, 0.55f}), kWhite);
  roots.push_back(add_node({{"name", "short_box"},
                            {"mesh", short_mesh},
                            {"translation", {0.4, 0.275, 0.35}},
                            {"rotation", RotationY(-18.0)},
                            {"extras", extras}}));
  const int tall_mesh = w.AddMesh("tall_box", Box({0.55f, 1.2f, 0.55f}), kWhite);
  roots.push_back(add_node({{"name", "tall_box"},
                            {"mesh", tall_mesh},
                            {"translation", {-0.38, 0.6, -0.35}},
                            {"rotation", RotationY(17.0)},
                            {"extras", extras}}));
  roots.push_back(add_node({{"name", "light"},
                            {"translation", {0.0, 1.9, 0.0}},
                            {"extensions", {{"KHR_lights_punctual", {{"light", 0}}}}}}));
  // The camera looks down its -Z, straight into the open side.
  roots.push_back(add_node({{"name", "camera"}, {"camera", 0}, {"translation", {0.0, 1.0, 3.4}}}));

  json doc = {
      {"asset", {{"version", "2.0"}, {"generator", "CloudGI make_cornell_box"}}},
      {"extensionsUsed", {"KHR_lights_punctual"}},
      {"extensions",
       {{"KHR_lights_punctual",
         {{"lights",
           {{{"name", "ceiling_light"},
             {"type", "point"},
             {"color", {1.0, 1.0, 1.0}},
             {"intensity", 50.0},
             {"range", 10.0}}}}}}}},
      {"scene", 0},
      {"scenes", {{{"name", "cornell_box"}, {"nodes", roots}}}},
      {"nodes", nodes},
      {"cameras",
       {{{"name", "camera"},
         {"type", "perspective"},
         {"perspective",
          {{"yfov", 0.69}, {"aspectRatio", 1.0}, {"znear", 0.05}, {"zfar", 50.0}}}}}},
      {"materials",
       {Material("white", 0.73, 0.73, 0.73), Material("red", 0.63, 0.065, 0.05),
        Material("green", 0.14, 0.45, 0.091)}},
  };
  return w.Finish(std::move(doc));
}

}  // namespace

int main(int argc, char** argv) {
  const std::string out = argc > 1 ? argv[1] : "cornell_box.gltf";
  std::ofstream file(out, std::ios::binary);
  file << BuildScene().dump(1) << "\n";
  if (!file.good()) {
    std::fprintf(stderr, "make_cornell_box: cannot write %s\n", out.c_str());
    return 1;
  }
  std::printf("wrote %s\n", out.c_str());
  return 0;
}
