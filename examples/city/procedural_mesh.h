// Building blocks for procedural scenes made of flat rectangles: a platform-independent PRNG,
// lightmap-ready meshes (non-overlapping TEXCOORD_1 charts at one world-to-UV scale) and a way
// to register them as models of a BakeInput. Used by bench/city_scene and examples/city.
//
// Object and world space: metres, +Y up (glTF convention).
#ifndef CLOUDGI_EXAMPLES_CITY_PROCEDURAL_MESH_H_
#define CLOUDGI_EXAMPLES_CITY_PROCEDURAL_MESH_H_

#include <cstddef>
#include <cstdint>
#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "common/mesh_blob.h"
#include "server/bake/bake.h"

namespace cloudgi {

// SplitMix64: tiny and fixed across platforms (std:: distributions are implementation-defined),
// so a seed gives the same scene on every machine.
class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed) {}
  uint64_t Next() {
    uint64_t z = (state_ += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  // Uniform in [lo, hi), from the top 24 bits (exact in float).
  float Uniform(float lo, float hi) {
    const float u = static_cast<float>(Next() >> 40) / static_cast<float>(1u << 24);
    return lo + (hi - lo) * u;
  }

 private:
  uint64_t state_;
};

// One planar rectangle of a mesh: corners origin, origin+u, origin+u+v, origin+v (object space,
// metres); cross(u, v) points out of the surface, so the two triangles wind counter-clockwise.
struct Face {
  glm::vec3 origin, u, v;
};

// A lightmap chart before normalisation, in metres; w >= h (the long side runs along chart x).
struct ChartSize {
  float w, h;
};

// Where a chart's corner lands in the layout, in metres before normalisation.
struct ChartPlacement {
  float x = 0, y = 0;
};

// Shelf packing of `charts`, visited in `order`, into rows of at most `row_width` metres, with
// `gap` metres between charts and around the border; writes (*out)[i] for every i in `order`
// (`out` must already have charts.size() entries). Returns the side of the square that holds
// them, in metres.
float PackShelves(const std::vector<ChartSize>& charts, float gap, float row_width,
                  const std::vector<size_t>& order, std::vector<ChartPlacement>* out);

// Cuts faces longer than 4x their width into pieces, so a pole's long thin sides pack into a
// squarish lightmap instead of leaving most of it empty (as a lightmap UV packer would).
std::vector<Face> SplitLongFaces(const std::vector<Face>& faces);

// Builds a mesh of flat-shaded rectangles whose lightmap UVs (TEXCOORD_1) are non-overlapping
// charts at one uniform world-to-UV scale, so the texel density is the same on every face.
// `gap` (metres) separates the charts: 2 texels at the intended density keeps them apart at
// the lightmap size LightmapSizeFor picks. TEXCOORD_0 repeats TEXCOORD_1 (no textures). One
// primitive.
MeshData MakeMesh(const std::vector<Face>& faces, float gap);

// The same with one primitive per group (one material each), all charts in one layout.
// MakeMesh(faces, gap) == MakeMesh({faces}, gap). Empty groups give empty primitives, which
// ValidateMesh accepts but a glTF file cannot hold: don't pass them.
MeshData MakeMesh(const std::vector<std::vector<Face>>& groups, float gap);

// The five visible faces of a w x h x d box (x, y, z) standing on y = 0, centred on the origin
// in XZ (the bottom touches the ground and is left out).
std::vector<Face> BoxFaces(float w, float h, float d);

// Registers `mesh` under its digest in `input->meshes` (identical meshes share one entry) and
// adds model `id` with one material per primitive and `world` (object -> world). `name` is the
// model's mesh name for messages (and the glTF mesh name when written out); "" = `id`.
void AddMeshModel(const std::string& id, const std::vector<std::string>& material_ids,
                  MeshData mesh, const glm::mat4& world, BakeInput* input,
                  const std::string& name = "");

}  // namespace cloudgi

#endif  // CLOUDGI_EXAMPLES_CITY_PROCEDURAL_MESH_H_
