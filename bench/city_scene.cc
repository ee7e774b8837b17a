#include "bench/city_scene.h"

#include <algorithm>
#include <cmath>
#include <glm/gtc/matrix_transform.hpp>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/mesh_blob.h"
#include "common/status_macros.h"
#include "examples/city/procedural_mesh.h"

namespace cloudgi {
namespace {

// World-XZ bounding rectangle of a placed object.
struct Footprint {
  glm::vec2 centre;
  glm::vec2 half;  // half extents along world X and Z, metres
  float height;
};

// How objects of one kind are yawed about +Y.
enum class Yaw { kAny, kSlight, kRightAngle };

class Builder {
 public:
  Builder(const CityOptions& o, BakeInput* input)
      : o_(o), in_(input), rng_(o.seed), gap_(2.0f / o.texel_density) {
    half_ = o.tiles_per_side * o.tile_size / 2;
  }

  void AddMaterials() {
    const std::pair<const char*, glm::vec3> list[] = {
        {"asphalt", {0.25f, 0.25f, 0.27f}}, {"concrete", {0.55f, 0.55f, 0.52f}},
        {"brick", {0.55f, 0.30f, 0.22f}},   {"plaster", {0.80f, 0.78f, 0.72f}},
        {"wood", {0.50f, 0.36f, 0.20f}},    {"metal", {0.40f, 0.42f, 0.45f}},
    };
    for (const auto& [id, color] : list) {
      Material m;
      m.id = id;
      m.base_color_factor = glm::vec4(color, 1.0f);
      in_->scene.materials[id] = m;
    }
  }

  void AddGround() {
    const float t = o_.tile_size;
    for (int i = 0; i < o_.tiles_per_side; ++i) {
      for (int j = 0; j < o_.tiles_per_side; ++j) {
        const Face top{{-t / 2, 0, t / 2}, {t, 0, 0}, {0, 0, -t}};
        const glm::vec3 at(-half_ + (i + 0.5f) * t, 0, -half_ + (j + 0.5f) * t);
        AddModel(absl::StrFormat("ground/tile_%d_%d", i, j), "asphalt", MakeMesh({top}, gap_),
                 glm::translate(glm::mat4(1.0f), at));
      }
    }
  }

  // Places `count` boxes of the size ranges given, each on a free spot of the ground.
  absl::Status AddBoxes(const char* kind, int count, glm::vec2 w_range, glm::vec2 d_range,
                        glm::vec2 h_range, Yaw yaw, const std::vector<const char*>& materials) {
    for (int k = 0; k < count; ++k) {
      const float w = rng_.Uniform(w_range.x, w_range.y);
      const float d = rng_.Uniform(d_range.x, d_range.y);
      const float h = rng_.Uniform(h_range.x, h_range.y);
      float angle = rng_.Uniform(0.0f, 3.14159265f);
      if (yaw == Yaw::kSlight) angle = rng_.Uniform(-0.3f, 0.3f);
      if (yaw == Yaw::kRightAngle) angle = (rng_.Next() & 1) ? 1.5707964f : 0.0f;
      const char* material = materials[rng_.Next() % materials.size()];
      const float c = std::abs(std::cos(angle)), s = std::abs(std::sin(angle));
      const glm::vec2 half(0.5f * (c * w + s * d), 0.5f * (s * w + c * d));
      ASSIGN_OR_RETURN(const glm::vec2 at, FreeSpot(half, absl::StrCat(kind, "/", k)));
      spots_.push_back({at, half, h});
      glm::mat4 world = glm::translate(glm::mat4(1.0f), glm::vec3(at.x, 0, at.y));
      world = glm::rotate(world, angle, glm::vec3(0, 1, 0));
      AddModel(absl::StrFormat("%s/%02d", kind, k), material, MakeMesh(BoxFaces(w, h, d), gap_),
               world);
    }
    return absl::OkStatus();
  }

  // Point lights a few metres up, outside every object taller than the light, ranges 3-15 m
  // (street-lamp to floodlight), warm to cool white; plus the sun.
  void AddLights() {
    Rng rng(o_.seed ^ 0x11947500ull);  // own stream: geometry does not depend on light count
    for (int k = 0; k < o_.point_lights; ++k) {
      Light l;
      l.id = absl::StrFormat("light/point_%03d", k);
      for (int tries = 0; tries < 64; ++tries) {
        l.position = {rng.Uniform(-half_, half_), rng.Uniform(1.5f, 6.0f),
                      rng.Uniform(-half_, half_)};
        if (!InsideObject(l.position)) break;
      }
      l.range = rng.Uniform(3.0f, 15.0f);
      l.intensity = rng.Uniform(20.0f, 400.0f);  // cd
      const float warmth = rng.Uniform(0.0f, 1.0f);
      l.color = glm::mix(glm::vec3(0.8f, 0.9f, 1.0f), glm::vec3(1.0f, 0.75f, 0.45f), warmth);
      in_->scene.lights[l.id] = l;
    }
    Light sun;
    sun.id = "light/sun";
    sun.type = LightType::kDirectional;
    sun.intensity = 20000.0f;  // lux: a hazy afternoon
    sun.color = {1.0f, 0.95f, 0.85f};
    sun.direction = glm::normalize(glm::vec3(-0.4f, -1.0f, -0.3f));
    in_->scene.lights[sun.id] = sun;
  }

 private:
  absl::StatusOr<glm::vec2> FreeSpot(glm::vec2 half, const std::string& what) {
    const float margin = 0.5f;  // metres of street between objects
    const glm::vec2 lim = glm::vec2(half_) - half - margin;
    for (int tries = 0; tries < 4000 && lim.x > 0 && lim.y > 0; ++tries) {
      const glm::vec2 c(rng_.Uniform(-lim.x, lim.x), rng_.Uniform(-lim.y, lim.y));
      bool free = true;
      for (const Footprint& f : spots_) {
        const glm::vec2 gap = glm::abs(c - f.centre) - f.half - half;
        if (gap.x < margin && gap.y < margin) {
          free = false;
          break;
        }
      }
      if (free) return c;
    }
    return absl::InvalidArgumentError(absl::StrCat(
        "city scene: no free ground for '", what, "' (", 2 * half.x, " x ", 2 * half.y,
        " m); the level is too crowded for this many objects: use fewer or more tiles"));
  }

  bool InsideObject(const glm::vec3& p) const {
    for (const Footprint& f : spots_) {
      const glm::vec2 gap = glm::abs(glm::vec2(p.x, p.z) - f.centre) - f.half;
      if (p.y < f.height + 0.5f && gap.x < 0.5f && gap.y < 0.5f) return true;
    }
    return false;
  }

  void AddModel(const std::string& id, const char* material, MeshData mesh,
                const glm::mat4& world) {
    AddMeshModel(id, {material}, std::move(mesh), world, in_);
  }

  const CityOptions& o_;
  BakeInput* in_;
  Rng rng_;
  float gap_;  // metres between lightmap charts: 2 texels at the requested density
  float half_ = 0;
  std::vector<Footprint> spots_;
};

}  // namespace

CityOptions CityOptions::Quick() {
  CityOptions o;
  o.tiles_per_side = 2;
  o.buildings = 2;
  o.crates = 3;
  o.walls = 1;
  o.poles = 2;
  o.texel_density = 4.0f;
  return o;
}

absl::StatusOr<BakeInput> MakeCityScene(const CityOptions& o) {
  if (o.tiles_per_side < 1 || !(o.tile_size > 0) || !(o.texel_density > 0) || o.point_lights < 0 ||
      o.buildings < 0 || o.crates < 0 || o.walls < 0 || o.poles < 0 || o.supersample < 1) {
    return absl::InvalidArgumentError(
        "city scene: tiles_per_side, tile_size, texel_density and supersample must be positive "
        "and object/light counts >= 0");
  }
  BakeInput input;
  input.settings.texel_density = o.texel_density;
  input.settings.supersample = o.supersample;
  Builder b(o, &input);
  b.AddMaterials();
  b.AddGround();
  // Largest first, so the crowded end of the placement only has small objects left to fit.
  RETURN_IF_ERROR(b.AddBoxes("building", o.buildings, {3.5f, 7.0f}, {3.5f, 7.0f}, {3.0f, 8.0f},
                             Yaw::kSlight, {"concrete", "brick", "plaster"}));
  RETURN_IF_ERROR(b.AddBoxes("wall", o.walls, {5.0f, 10.0f}, {0.3f, 0.3f}, {2.0f, 3.0f},
                             Yaw::kRightAngle, {"concrete", "brick"}));
  RETURN_IF_ERROR(b.AddBoxes("crate", o.crates, {1.0f, 2.5f}, {1.0f, 2.5f}, {1.0f, 2.5f}, Yaw::kAny,
                             {"wood", "metal"}));
  RETURN_IF_ERROR(
      b.AddBoxes("pole", o.poles, {0.2f, 0.2f}, {0.2f, 0.2f}, {4.0f, 6.0f}, Yaw::kAny, {"metal"}));
  b.AddLights();
  for (const auto& [id, model] : input.scene.models) {
    RETURN_IF_ERROR(
        ValidateMesh(input.meshes.at(model.mesh.hash), absl::StrCat("model '", id, "'")));
  }
  return input;
}

int64_t CityTexels(const BakeInput& input) {
  int64_t total = 0;
  for (const auto& [id, model] : input.scene.models) {
    const int size = LightmapSizeFor(model, input.meshes.at(model.mesh.hash), input.settings);
    total += static_cast<int64_t>(size) * size;
  }
  return total;
}

}  // namespace cloudgi
