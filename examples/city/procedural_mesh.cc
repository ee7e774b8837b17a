#include "examples/city/procedural_mesh.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "common/digest.h"

namespace cloudgi {

float PackShelves(const std::vector<ChartSize>& charts, float gap, float row_width,
                  const std::vector<size_t>& order, std::vector<ChartPlacement>* out) {
  float x = gap, y = gap, row_h = 0, used_w = 0;
  for (size_t i : order) {
    const ChartSize& c = charts[i];
    if (x > gap && x + c.w + gap > row_width) {
      x = gap;
      y += row_h + gap;
      row_h = 0;
    }
    (*out)[i].x = x;
    (*out)[i].y = y;
    x += c.w + gap;
    used_w = std::max(used_w, x);
    row_h = std::max(row_h, c.h);
  }
  return std::max(used_w, y + row_h + gap);
}

std::vector<Face> SplitLongFaces(const std::vector<Face>& faces) {
  std::vector<Face> out;
  for (const Face& f : faces) {
    const float lu = glm::length(f.u), lv = glm::length(f.v);
    const bool along_u = lu >= lv;
    const int pieces =
        std::max(1, static_cast<int>(std::ceil(std::max(lu, lv) / (4.0f * std::min(lu, lv)))));
    for (int k = 0; k < pieces; ++k) {
      const float t0 = static_cast<float>(k) / pieces;
      if (along_u) {
        out.push_back({f.origin + t0 * f.u, f.u / static_cast<float>(pieces), f.v});
      } else {
        out.push_back({f.origin + t0 * f.v, f.u, f.v / static_cast<float>(pieces)});
      }
    }
  }
  return out;
}

MeshData MakeMesh(const std::vector<Face>& faces, float gap) {
  return MakeMesh(std::vector<std::vector<Face>>{faces}, gap);
}

MeshData MakeMesh(const std::vector<std::vector<Face>>& groups, float gap) {
  // All groups' faces in one list; group g owns faces [group_end[g - 1], group_end[g]).
  std::vector<Face> faces;
  std::vector<size_t> group_end;
  for (const std::vector<Face>& group : groups) {
    const std::vector<Face> split = SplitLongFaces(group);
    faces.insert(faces.end(), split.begin(), split.end());
    group_end.push_back(faces.size());
  }
  std::vector<ChartSize> charts;
  double area = 0;
  float widest = 0;
  for (const Face& f : faces) {
    const float lu = glm::length(f.u), lv = glm::length(f.v);
    charts.push_back({std::max(lu, lv), std::min(lu, lv)});
    area += static_cast<double>(charts.back().w + gap) * (charts.back().h + gap);
    widest = std::max(widest, charts.back().w + 2 * gap);
  }
  std::vector<size_t> order(faces.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return charts[a].h > charts[b].h; });
  // Try a few shelf widths, keep the smallest square.
  std::vector<ChartPlacement> best(faces.size()), trial(faces.size());
  float side = 0;
  const float base = static_cast<float>(std::sqrt(area));
  for (int step = 0; step <= 16; ++step) {
    const float row_width = std::max(widest, base * (1.0f + step / 16.0f));
    const float s = PackShelves(charts, gap, row_width, order, &trial);
    if (side == 0 || s < side) {
      side = s;
      best = trial;
    }
  }
  MeshData mesh;
  size_t i = 0;
  for (size_t group_last : group_end) {
    const uint32_t first_index = static_cast<uint32_t>(mesh.indices.size());
    for (; i < group_last; ++i) {
      const Face& f = faces[i];
      const glm::vec3 n = glm::normalize(glm::cross(f.u, f.v));
      // The chart's long side runs along chart x: a face longer along v lies rotated.
      const bool rotated = glm::length(f.v) > glm::length(f.u);
      const uint32_t first = static_cast<uint32_t>(mesh.positions.size());
      const glm::vec2 corners[4] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};  // (s along u, t along v)
      for (const glm::vec2& st : corners) {
        mesh.positions.push_back(f.origin + st.x * f.u + st.y * f.v);
        mesh.normals.push_back(n);
        const glm::vec2 chart = rotated ? glm::vec2(st.y * charts[i].w, st.x * charts[i].h)
                                        : glm::vec2(st.x * charts[i].w, st.y * charts[i].h);
        mesh.uv1.push_back((glm::vec2(best[i].x, best[i].y) + chart) / side);
      }
      for (uint32_t k : {0u, 1u, 2u, 0u, 2u, 3u}) mesh.indices.push_back(first + k);
    }
    const uint32_t end = static_cast<uint32_t>(mesh.indices.size());
    mesh.primitives.push_back({first_index, end - first_index});
  }
  mesh.uv0 = mesh.uv1;  // no textures in these scenes; uv0 only keeps the mesh complete
  return mesh;
}

std::vector<Face> BoxFaces(float w, float h, float d) {
  const float a = w / 2, b = d / 2;
  return {
      {{-a, h, b}, {w, 0, 0}, {0, 0, -d}},  // +Y
      {{a, 0, b}, {0, 0, -d}, {0, h, 0}},   // +X
      {{-a, 0, -b}, {0, 0, d}, {0, h, 0}},  // -X
      {{-a, 0, b}, {w, 0, 0}, {0, h, 0}},   // +Z
      {{a, 0, -b}, {-w, 0, 0}, {0, h, 0}},  // -Z
  };
}

void AddMeshModel(const std::string& id, const std::vector<std::string>& material_ids,
                  MeshData mesh, const glm::mat4& world, BakeInput* input,
                  const std::string& name) {
  const std::string bytes = EncodeMesh(mesh);
  Model m;
  m.id = id;
  m.name = name.empty() ? id : name;
  m.mesh = DigestOf(bytes);
  m.material_ids = material_ids;
  m.world = world;
  input->meshes[m.mesh.hash] = std::move(mesh);
  input->scene.models[id] = std::move(m);
}

}  // namespace cloudgi
