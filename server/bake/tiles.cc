#include "server/bake/tiles.h"

#include <cmath>
#include <map>
#include <set>
#include <utility>

namespace cloudgi {

std::vector<Tile> PlanTiles(const std::vector<Bounds>& model_bounds, float size, float margin,
                            glm::vec2 origin) {
  auto cell_of = [&](glm::vec2 p) {
    return glm::ivec2(static_cast<int>(std::floor((p.x - origin.x) / size)),
                      static_cast<int>(std::floor((p.y - origin.y) / size)));
  };
  // Keyed (z, x): the map's order is the plan's order.
  std::map<std::pair<int, int>, Tile> tiles;
  for (size_t m = 0; m < model_bounds.size(); ++m) {
    const Bounds& b = model_bounds[m];
    const glm::vec2 centre(0.5f * (b.lo.x + b.hi.x), 0.5f * (b.lo.z + b.hi.z));
    const glm::ivec2 c = cell_of(centre);
    Tile& t = tiles[{c.y, c.x}];
    t.cell = c;
    t.lo = origin + glm::vec2(c) * size;
    t.hi = t.lo + glm::vec2(size);
    t.owned.push_back(m);
  }
  for (auto& [key, t] : tiles) {
    const glm::vec2 lo = t.lo - glm::vec2(margin), hi = t.hi + glm::vec2(margin);
    for (size_t m = 0; m < model_bounds.size(); ++m) {
      const Bounds& b = model_bounds[m];
      if (b.hi.x >= lo.x && b.lo.x <= hi.x && b.hi.z >= lo.y && b.lo.z <= hi.y) {
        t.nearby.push_back(m);
      }
    }
  }
  std::vector<Tile> out;
  out.reserve(tiles.size());
  for (auto& [key, t] : tiles) out.push_back(std::move(t));
  return out;
}

std::vector<TileRun> TileRuns(const std::vector<Tile>& tiles, const std::vector<int64_t>& counts,
                              int64_t at_least) {
  std::vector<TileRun> runs;
  std::set<size_t> seen;  // the last run's nearby models
  int64_t held = 0;
  for (size_t t = 0; t < tiles.size(); ++t) {
    if (runs.empty() || held >= at_least || tiles[t].cell.y != tiles[t - 1].cell.y) {
      runs.push_back({t, t, {}});
      seen.clear();
      held = 0;
    }
    TileRun& run = runs.back();
    run.end = t + 1;
    held += counts[t];
    for (const size_t m : tiles[t].nearby) {
      if (seen.insert(m).second) run.nearby.push_back(m);
    }
  }
  return runs;
}

}  // namespace cloudgi
