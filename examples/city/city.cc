#include "examples/city/city.h"

#include <algorithm>
#include <cmath>
#include <glm/gtc/matrix_transform.hpp>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/mesh_blob.h"
#include "common/status_macros.h"
#include "examples/city/procedural_mesh.h"

namespace cloudgi {
namespace {

// Street grid (metres). Block sizes are drawn from this range and then fitted so the grid
// fills the side exactly; streets keep their drawn widths.
constexpr float kStreetMin = 10.0f, kStreetMax = 14.0f;
constexpr float kBlockMin = 80.0f, kBlockMax = 120.0f;
constexpr float kPavement = 3.5f;  // pavement ring inside each block's edge; buildings stay off it

// Building lots: a block's inside is cut (binary splits of the longer side) into lots no
// shorter than kMinLot and at most 18-42 m long; each lot holds one building inset by
// 0.5-1.5 m per side, so footprints are ~8-41 m and neighbours are at least 1 m apart.
constexpr float kMinLot = 11.0f;
constexpr float kStorey = 3.2f;      // metres per floor
constexpr float kMaxHeight = 60.0f;  // ordinary buildings
constexpr float kTowerMin = 65.0f, kTowerMax = 130.0f;

// Street lamps stand on the pavement this far in from the kerb, about every kLampSpacing metres
// along each street segment, alternating sides.
constexpr float kLampInset = 1.0f;
constexpr float kLampSpacing = 36.0f;
constexpr float kPoleWidth = 0.2f, kPoleHeight = 6.0f;
constexpr float kLampAbovePole = 0.3f;  // the light sits just above the pole (not inside it)

constexpr float kParkProbability = 0.12f;

// An axis-aligned rectangle in world XZ (x, z), metres.
struct Rect {
  glm::vec2 lo, hi;
  glm::vec2 size() const { return hi - lo; }
  glm::vec2 centre() const { return 0.5f * (lo + hi); }
};

// An interval along one world axis, metres.
struct Span {
  float lo, hi;
  float size() const { return hi - lo; }
  float mid() const { return 0.5f * (lo + hi); }
};

// Along one axis the grid is street 0, block 0, street 1, ..., block n-1, street n, from
// -side/2 to +side/2 (a street runs along every edge of the world).
struct AxisLayout {
  std::vector<Span> streets;  // n + 1
  std::vector<Span> blocks;   // n
};

// A seed for one independent stream (kind, i, j): each block's contents depend only on the
// seed and the block, not on how many blocks came before it.
uint64_t SubSeed(uint64_t seed, uint64_t kind, uint64_t i, uint64_t j) {
  Rng rng(seed ^ (kind << 56) ^ (i << 28) ^ j);
  rng.Next();
  return rng.Next();
}

AxisLayout LayoutAxis(float side, Rng* rng) {
  const float mean_street = 0.5f * (kStreetMin + kStreetMax);
  const float mean_block = 0.5f * (kBlockMin + kBlockMax);
  const int n =
      std::max(1, static_cast<int>(std::lround((side - mean_street) / (mean_block + mean_street))));
  std::vector<float> streets(n + 1), blocks(n);
  float street_total = 0, block_total = 0;
  for (int k = 0; k <= n; ++k) {
    streets[k] = rng->Uniform(kStreetMin, kStreetMax);
    street_total += streets[k];
    if (k < n) {
      blocks[k] = rng->Uniform(kBlockMin, kBlockMax);
      block_total += blocks[k];
    }
  }
  // Fit the blocks to the side: move each block towards the range limit on the residual's
  // side in proportion to its room there, so blocks stay within [kBlockMin, kBlockMax] when the
  // residual fits in that room (typical from three blocks per axis up); otherwise every block
  // ends up beyond the limit by the same amount (small worlds: 170 m has one 146 m block).
  const float residual = side - street_total - block_total;
  const float limit = residual > 0 ? kBlockMax : kBlockMin;
  float room = 0;
  for (float b : blocks) room += limit - b;
  const float t = room != 0 ? std::min(1.0f, residual / room) : 0.0f;
  const float extra = (residual - t * room) / static_cast<float>(n);
  for (float& b : blocks) b += t * (limit - b) + extra;
  AxisLayout out;
  float at = -0.5f * side;
  for (int k = 0; k <= n; ++k) {
    // The last street ends exactly on the world's edge, whatever the rounding on the way.
    const float end = k == n ? 0.5f * side : at + streets[k];
    out.streets.push_back({at, end});
    at = end;
    if (k < n) {
      out.blocks.push_back({at, at + blocks[k]});
      at += blocks[k];
    }
  }
  return out;
}

// A horizontal rectangle facing +Y at height y, in the object space of a model at `origin`.
Face FlatRect(const Rect& r, float y, glm::vec2 origin) {
  const glm::vec2 lo = r.lo - origin, hi = r.hi - origin;
  return {{lo.x, y, hi.y}, {hi.x - lo.x, 0, 0}, {0, 0, lo.y - hi.y}};
}

// `faces` moved by `offset` (object space).
std::vector<Face> Moved(std::vector<Face> faces, glm::vec3 offset) {
  for (Face& f : faces) f.origin += offset;
  return faces;
}

glm::mat4 At(glm::vec2 xz) { return glm::translate(glm::mat4(1.0f), glm::vec3(xz.x, 0, xz.y)); }

// Building materials with their weights (out of 100).
struct WeightedMaterial {
  const char* id;
  int weight;
};
constexpr WeightedMaterial kFacades[] = {
    {"plaster", 30}, {"brick", 25}, {"concrete", 20}, {"stone_light", 15}, {"glass_dark", 10}};

const char* PickFacade(Rng* rng) {
  int roll = static_cast<int>(rng->Next() % 100);
  for (const WeightedMaterial& m : kFacades) {
    if (roll < m.weight) return m.id;
    roll -= m.weight;
  }
  return kFacades[0].id;
}

class CityBuilder {
 public:
  CityBuilder(const CityWorldOptions& o, BakeInput* input)
      : o_(o), in_(input), gap_(2.0f / o.texel_density), half_(0.5f * o.side_m) {}

  void Build() {
    AddMaterials();
    Rng layout_x(SubSeed(o_.seed, 1, 0, 0)), layout_z(SubSeed(o_.seed, 1, 1, 0));
    x_ = LayoutAxis(o_.side_m, &layout_x);
    z_ = LayoutAxis(o_.side_m, &layout_z);
    AddStreets();
    for (size_t i = 0; i < x_.blocks.size(); ++i) {
      for (size_t j = 0; j < z_.blocks.size(); ++j) {
        AddBlock(static_cast<int>(i), static_cast<int>(j));
      }
    }
    AddLamps();
    AddSunAndSky();
  }

 private:
  void AddMaterials() {
    // Linear base colours (albedo): dark asphalt, mid-grey paving, saturated but dark
    // vegetation, as measured albedos go (~0.05-0.75).
    const std::pair<const char*, glm::vec3> list[] = {
        {"asphalt", {0.07f, 0.07f, 0.075f}},    {"pavement", {0.38f, 0.37f, 0.35f}},
        {"paving", {0.30f, 0.27f, 0.24f}},      {"grass", {0.09f, 0.20f, 0.05f}},
        {"plaster", {0.74f, 0.69f, 0.60f}},     {"brick", {0.42f, 0.17f, 0.11f}},
        {"concrete", {0.50f, 0.50f, 0.48f}},    {"glass_dark", {0.05f, 0.07f, 0.09f}},
        {"stone_light", {0.70f, 0.66f, 0.57f}}, {"bark", {0.12f, 0.08f, 0.05f}},
        {"foliage", {0.05f, 0.15f, 0.04f}},     {"metal", {0.30f, 0.31f, 0.33f}},
    };
    for (const auto& [id, color] : list) {
      Material m;
      m.id = id;
      m.base_color_factor = glm::vec4(color, 1.0f);
      in_->scene.materials[id] = m;
    }
  }

  // One flat asphalt model per street segment between two crossings and one per crossing, so
  // no street model is longer than a block.
  void AddStreets() {
    for (size_t j = 0; j < z_.streets.size(); ++j) {
      for (size_t i = 0; i < x_.blocks.size(); ++i) {
        AddGroundRect(absl::StrFormat("street/x_%02d_%02d", j, i),
                      {{x_.blocks[i].lo, z_.streets[j].lo}, {x_.blocks[i].hi, z_.streets[j].hi}});
      }
    }
    for (size_t i = 0; i < x_.streets.size(); ++i) {
      for (size_t j = 0; j < z_.blocks.size(); ++j) {
        AddGroundRect(absl::StrFormat("street/z_%02d_%02d", i, j),
                      {{x_.streets[i].lo, z_.blocks[j].lo}, {x_.streets[i].hi, z_.blocks[j].hi}});
      }
    }
    for (size_t i = 0; i < x_.streets.size(); ++i) {
      for (size_t j = 0; j < z_.streets.size(); ++j) {
        AddGroundRect(absl::StrFormat("street/crossing_%02d_%02d", i, j),
                      {{x_.streets[i].lo, z_.streets[j].lo}, {x_.streets[i].hi, z_.streets[j].hi}});
      }
    }
  }

  void AddGroundRect(const std::string& id, const Rect& r) {
    const glm::vec2 c = r.centre();
    AddMeshModel(id, {"asphalt"}, MakeMesh({FlatRect(r, 0, c)}, gap_), At(c), in_);
  }

  void AddBlock(int i, int j) {
    const std::string prefix = absl::StrFormat("block_%02d_%02d", i, j);
    Rng rng(SubSeed(o_.seed, 2, i, j));
    const Rect block{{x_.blocks[i].lo, z_.blocks[j].lo}, {x_.blocks[i].hi, z_.blocks[j].hi}};
    const Rect inner{block.lo + kPavement, block.hi - kPavement};
    const bool park = rng.Uniform(0.0f, 1.0f) < kParkProbability;
    AddBlockGround(prefix, block, inner, park ? "grass" : "paving");
    if (park) {
      AddPark(prefix, inner, &rng);
    } else {
      AddBuildings(prefix, inner, &rng);
    }
  }

  // The pavement ring (two full-width strips and two between them) and the block's inside:
  // one model, two primitives, faces edge to edge without overlap.
  void AddBlockGround(const std::string& prefix, const Rect& block, const Rect& inner,
                      const char* inside_material) {
    const glm::vec2 c = block.centre();
    const std::vector<Face> ring = {
        FlatRect({block.lo, {block.hi.x, inner.lo.y}}, 0, c),
        FlatRect({{block.lo.x, inner.hi.y}, block.hi}, 0, c),
        FlatRect({{block.lo.x, inner.lo.y}, {inner.lo.x, inner.hi.y}}, 0, c),
        FlatRect({{inner.hi.x, inner.lo.y}, {block.hi.x, inner.hi.y}}, 0, c),
    };
    AddMeshModel(prefix + "/ground", {"pavement", inside_material},
                 MakeMesh({ring, {FlatRect(inner, 0, c)}}, gap_), At(c), in_);
  }

  // Binary splits of the longer side until every lot is short enough (or too small to split).
  static void SplitLots(const Rect& r, Rng* rng, std::vector<Rect>* lots) {
    const glm::vec2 size = r.size();
    const bool along_x = size.x >= size.y;
    const float len = along_x ? size.x : size.y;
    const float limit = rng->Uniform(18.0f, 42.0f);
    if (len <= limit || len < 2 * kMinLot) {
      lots->push_back(r);
      return;
    }
    const float cut = std::clamp(len * rng->Uniform(0.3f, 0.7f), kMinLot, len - kMinLot);
    Rect a = r, b = r;
    if (along_x) {
      a.hi.x = b.lo.x = r.lo.x + cut;
    } else {
      a.hi.y = b.lo.y = r.lo.y + cut;
    }
    SplitLots(a, rng, lots);
    SplitLots(b, rng, lots);
  }

  // How central (x, z) is: 1 at the origin, 0 on the world's edge. Buildings grow taller
  // towards the centre (a downtown).
  float Centrality(glm::vec2 p) const {
    return 1.0f - std::max(std::abs(p.x), std::abs(p.y)) / half_;
  }

  void AddBuildings(const std::string& prefix, const Rect& inner, Rng* rng) {
    std::vector<Rect> lots;
    SplitLots(inner, rng, &lots);
    int n = 0;
    for (const Rect& lot : lots) {
      // Lots that do not touch the inside's edge are back yards more often than not; a few
      // street-side lots stay empty too (plazas, car parks).
      const bool street_side = lot.lo.x == inner.lo.x || lot.lo.y == inner.lo.y ||
                               lot.hi.x == inner.hi.x || lot.hi.y == inner.hi.y;
      const float empty_odds = street_side ? 0.04f : 0.55f;
      // Draw everything first so the stream does not depend on which lots stay empty.
      const float inset[4] = {rng->Uniform(0.5f, 1.5f), rng->Uniform(0.5f, 1.5f),
                              rng->Uniform(0.5f, 1.5f), rng->Uniform(0.5f, 1.5f)};
      const float empty_roll = rng->Uniform(0.0f, 1.0f);
      const float floors_roll = rng->Uniform(0.0f, 1.0f);
      const float tower_roll = rng->Uniform(0.0f, 1.0f);
      const float tower_height = rng->Uniform(kTowerMin, kTowerMax);
      const float roof_roll = rng->Uniform(0.0f, 1.0f);
      const glm::vec3 roof_size(rng->Uniform(0.2f, 0.4f), rng->Uniform(2.0f, 4.0f),
                                rng->Uniform(0.2f, 0.4f));
      const glm::vec2 roof_at(rng->Uniform(-1.0f, 1.0f), rng->Uniform(-1.0f, 1.0f));
      const char* facade = PickFacade(rng);
      if (empty_roll < empty_odds) continue;

      const Rect fp{lot.lo + glm::vec2(inset[0], inset[1]), lot.hi - glm::vec2(inset[2], inset[3])};
      const glm::vec2 size = fp.size(), c = fp.centre();
      const float central = Centrality(c);
      const int floors = 1 + static_cast<int>(floors_roll * (2.0f + 14.0f * central));
      float h = std::min(kMaxHeight, 1.0f + kStorey * static_cast<float>(floors));
      const bool tower = std::min(size.x, size.y) >= 16.0f && tower_roll < 0.12f * central;
      if (tower) {
        h = tower_height;
        if (std::string_view(facade) != "concrete") facade = "glass_dark";
      }
      std::vector<Face> faces = BoxFaces(size.x, h, size.y);
      // Plant rooms and lift housings on the roofs of taller buildings.
      if (h > 12.0f && roof_roll < 0.5f) {
        const glm::vec3 rs(roof_size.x * size.x, roof_size.y, roof_size.z * size.y);
        const glm::vec2 room = 0.5f * (glm::vec2(size.x, size.y) - glm::vec2(rs.x, rs.z)) - 0.5f;
        const glm::vec3 at(roof_at.x * room.x, h, roof_at.y * room.y);
        const std::vector<Face> unit = Moved(BoxFaces(rs.x, rs.y, rs.z), at);
        faces.insert(faces.end(), unit.begin(), unit.end());
      }
      AddMeshModel(absl::StrFormat("%s/building_%02d", prefix, n++), {facade},
                   MakeMesh(faces, gap_), At(c), in_);
    }
  }

  // Trees (a trunk and a box crown) and low planters with grass on top, scattered over the
  // park's inside without touching each other.
  void AddPark(const std::string& prefix, const Rect& inner, Rng* rng) {
    const glm::vec2 size = inner.size();
    const float area = size.x * size.y;
    const int trees = static_cast<int>(area / 180.0f);
    const int planters = std::max(1, static_cast<int>(area / 1200.0f));
    std::vector<Rect> taken;
    // Returns a free spot for a footprint of half extents `half`, or false after many tries.
    auto place = [&](glm::vec2 half, glm::vec2* at) {
      const float clearance = 1.0f;  // metres between neighbours' footprints
      const glm::vec2 lo = inner.lo + half + 0.5f, hi = inner.hi - half - 0.5f;
      if (lo.x >= hi.x || lo.y >= hi.y) return false;
      for (int tries = 0; tries < 64; ++tries) {
        const glm::vec2 p(rng->Uniform(lo.x, hi.x), rng->Uniform(lo.y, hi.y));
        bool free = true;
        for (const Rect& t : taken) {
          const glm::vec2 gap = glm::abs(p - t.centre()) - 0.5f * t.size() - half;
          if (gap.x < clearance && gap.y < clearance) {
            free = false;
            break;
          }
        }
        if (free) {
          taken.push_back({p - half, p + half});
          *at = p;
          return true;
        }
      }
      return false;
    };
    int n = 0;
    for (int k = 0; k < planters; ++k) {
      const glm::vec3 s(rng->Uniform(2.0f, 6.0f), rng->Uniform(0.4f, 0.8f),
                        rng->Uniform(1.0f, 3.0f));
      glm::vec2 at;
      if (!place(glm::vec2(s.x, s.z) * 0.5f, &at)) continue;
      std::vector<Face> box = BoxFaces(s.x, s.y, s.z);  // box[0] is the top
      const std::vector<Face> top = {box[0]};
      box.erase(box.begin());
      AddMeshModel(absl::StrFormat("%s/planter_%02d", prefix, n++), {"concrete", "grass"},
                   MakeMesh({box, top}, gap_), At(at), in_);
    }
    n = 0;
    for (int k = 0; k < trees; ++k) {
      const float trunk_w = rng->Uniform(0.3f, 0.5f), trunk_h = rng->Uniform(2.0f, 3.5f);
      const float crown_w = rng->Uniform(3.0f, 6.0f), crown_h = rng->Uniform(2.5f, 5.0f);
      glm::vec2 at;
      if (!place(glm::vec2(0.5f * crown_w), &at)) continue;
      std::vector<Face> trunk = BoxFaces(trunk_w, trunk_h, trunk_w);
      trunk.erase(trunk.begin());  // the top is inside the crown's bottom
      std::vector<Face> crown = Moved(BoxFaces(crown_w, crown_h, crown_w), {0, trunk_h, 0});
      const float a = 0.5f * crown_w;
      crown.push_back({{-a, trunk_h, -a}, {crown_w, 0, 0}, {0, 0, crown_w}});  // bottom, -Y
      AddMeshModel(absl::StrFormat("%s/tree_%02d", prefix, n++), {"bark", "foliage"},
                   MakeMesh({trunk, crown}, gap_), At(at), in_);
    }
  }

  // Lamps along every street segment, alternating between the blocks on either side (the
  // world's edge streets have blocks on one side only). Wider streets get brighter lamps.
  void AddLamps() {
    const MeshData pole = MakeMesh(BoxFaces(kPoleWidth, kPoleHeight, kPoleWidth), gap_);
    int n = 0;
    auto lamp = [&](glm::vec2 at, float street_width) {
      const float t = (street_width - kStreetMin) / (kStreetMax - kStreetMin);  // 0..1
      const std::string id = absl::StrFormat("lamp/%04d", n++);
      AddMeshModel(id, {"metal"}, pole, At(at), in_, "lamp_pole");
      Light l;
      l.id = id + "/light";
      l.type = LightType::kPoint;
      l.position = {at.x, kPoleHeight + kLampAbovePole, at.y};
      l.color = {1.0f, 0.82f, 0.60f};     // warm white (~3000 K)
      l.intensity = 600.0f + 300.0f * t;  // cd: ~15-20 lux on the street below
      l.range = 16.0f + 6.0f * t;         // metres
      l.source_size = 0.15f;              // lamp head radius, metres
      in_->scene.lights[l.id] = l;
    };
    // Positions along one segment; `sides` are the pavement lines (the other coordinate) with a
    // block behind them, one or two.
    auto segment = [&](const Span& along, const std::vector<float>& sides, bool along_x,
                       float street_width) {
      const int count = std::max(1, static_cast<int>(std::lround(along.size() / kLampSpacing)));
      const float step = along.size() / static_cast<float>(count);
      for (int k = 0; k < count; ++k) {
        const float s = along.lo + (static_cast<float>(k) + 0.5f) * step;
        const float side = sides[static_cast<size_t>(k) % sides.size()];
        lamp(along_x ? glm::vec2(s, side) : glm::vec2(side, s), street_width);
      }
    };
    for (int axis = 0; axis < 2; ++axis) {
      const bool along_x = axis == 0;
      const AxisLayout& across = along_x ? z_ : x_;  // the street lines of this direction
      const AxisLayout& along = along_x ? x_ : z_;   // the segments between crossings
      for (size_t line = 0; line < across.streets.size(); ++line) {
        std::vector<float> sides;
        if (line > 0) sides.push_back(across.blocks[line - 1].hi - kLampInset);
        if (line < across.blocks.size()) sides.push_back(across.blocks[line].lo + kLampInset);
        for (const Span& seg : along.blocks) {
          segment(seg, sides, along_x, across.streets[line].size());
        }
      }
    }
  }

  void AddSunAndSky() {
    Light sun;
    sun.id = "sun";
    sun.type = LightType::kDirectional;
    sun.intensity = 20000.0f;  // lux: a hazy afternoon
    sun.color = {1.0f, 0.95f, 0.85f};
    sun.direction = glm::normalize(glm::vec3(-0.45f, -0.8f, -0.4f));  // ~53 degrees up
    sun.source_size = 0.00925f;  // the sun's angular diameter, 0.53 degrees, in radians
    in_->scene.lights[sun.id] = sun;
    // A clear sky, bluish: ~4.6 klux on the ground from the whole hemisphere (pi * radiance).
    in_->scene.environment.sky_radiance = {1200.0f, 1450.0f, 1900.0f};  // cd/m^2
  }

  const CityWorldOptions& o_;
  BakeInput* in_;
  float gap_;   // metres between lightmap charts: 2 texels at the requested density
  float half_;  // half the side, metres
  AxisLayout x_, z_;
};

}  // namespace

absl::StatusOr<BakeInput> MakeCity(const CityWorldOptions& o) {
  if (!(o.side_m >= CityWorldOptions::kMinSide && o.side_m <= CityWorldOptions::kMaxSide)) {
    return absl::InvalidArgumentError(absl::StrCat("city: side ", o.side_m, " m is outside [",
                                                   CityWorldOptions::kMinSide, ", ",
                                                   CityWorldOptions::kMaxSide, "] m"));
  }
  if (!(o.texel_density > 0) || !std::isfinite(o.texel_density)) {
    return absl::InvalidArgumentError(
        absl::StrCat("city: texel density ", o.texel_density, " must be positive (texels/m)"));
  }
  BakeInput input;
  input.settings.texel_density = o.texel_density;
  CityBuilder(o, &input).Build();
  for (const auto& [id, model] : input.scene.models) {
    RETURN_IF_ERROR(
        ValidateMesh(input.meshes.at(model.mesh.hash), absl::StrCat("model '", id, "'")));
  }
  return input;
}

}  // namespace cloudgi
