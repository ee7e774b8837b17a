// A model's super-sampled lightmap raster cut into chunks (issue 3): every chunk is baked on its
// own (G-buffer, shadow masks, direct, indirect, down-sample), so memory and GPU bindings stay
// bounded and each chunk only pays for the lights and the sun shadow map that reach its part of
// the model.
#ifndef CLOUDGI_SERVER_BAKE_CHUNKS_H_
#define CLOUDGI_SERVER_BAKE_CHUNKS_H_

#include <glm/glm.hpp>
#include <optional>
#include <vector>

#include "common/mesh_blob.h"
#include "server/bake/lights.h"

namespace cloudgi {

// One chunk of a raster of `samples` x `samples` (row 0 = v 0, sample (x, y) centred at
// uv ((x + ½) / samples, (y + ½) / samples)).
struct SampleChunk {
  glm::ivec2 origin;  // first sample
  glm::ivec2 size;    // samples, a multiple of the supersample factor except at the far edges
};

// The raster cut on texel boundaries into chunks of at most `limit` samples per side (rounded
// down to a multiple of `factor`, at least one texel), row-major.
std::vector<SampleChunk> SampleChunks(int samples, int factor, int limit);

// World bounds (metres) of the part of the mesh whose TEXCOORD_1 falls in the chunk's UV
// rectangle: every triangle clipped to the rectangle in UV space, its clipped corners mapped
// to world space through the triangle's own affine UV -> world map. nullopt when no triangle
// meets the chunk (nothing to bake there).
std::optional<Bounds> ChunkWorldBounds(const MeshData& mesh, const glm::mat4& world,
                                       const SampleChunk& chunk, int samples);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_CHUNKS_H_
