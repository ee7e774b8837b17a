// Tiled baking (issue 5; design §4 step 1): a world-space grid over x and z (+Y is up). Each
// model's lightmap belongs to the tile holding its bounds' centre; a tile works on fine surfels
// of the models within tile + margin and sees everything else through the coarse whole-scene
// cloud. A model larger than a tile stays whole in the tile of its centre (never dropped or
// split) and is fine geometry for every tile whose margin it meets.
#ifndef CLOUDGI_SERVER_BAKE_TILES_H_
#define CLOUDGI_SERVER_BAKE_TILES_H_

#include <cstddef>
#include <cstdint>
#include <glm/glm.hpp>
#include <vector>

#include "server/bake/lights.h"

namespace cloudgi {

struct Tile {
  glm::ivec2 cell{0};            // grid cell: x = floor((x − origin.x) / size), y likewise for z
  glm::vec2 lo{0.0f}, hi{0.0f};  // the tile's x/z extent (m), without the margin
  std::vector<size_t> owned;     // models (scene-order indices) whose bounds' centre lies here
  std::vector<size_t> nearby;    // models whose bounds meet tile + margin (owned ones included)
};

// The non-empty tiles of a grid of `size` metres (> 0) anchored at `origin` (x, z), in cell
// order (z, then x): deterministic. `margin` (m, >= 0) widens each tile on every side for its
// `nearby` models.
std::vector<Tile> PlanTiles(const std::vector<Bounds>& model_bounds, float size, float margin,
                            glm::vec2 origin = glm::vec2(0.0f));

// Tiles taken together (a tiled bake's coarse solve, indirect.h): runs of consecutive tiles of
// one row (the same cell.y), each closed once its `counts` reach `at_least` or its row ends.
// `nearby` is the union of the run's tiles' nearby models, in order of first appearance.
struct TileRun {
  size_t first = 0, end = 0;  // tiles[first, end)
  std::vector<size_t> nearby;
};
std::vector<TileRun> TileRuns(const std::vector<Tile>& tiles, const std::vector<int64_t>& counts,
                              int64_t at_least);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_TILES_H_
