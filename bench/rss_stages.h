// The peak resident memory of a bake on either side of one progress event (bench_tiles: the
// "seams", so that the tiles' peak and the end's show apart), each tile's own (its start's RSS
// and its peak) and, within the tiles, each stage's; with a trace every stage's own peak
// (bench_tiles --rss-trace).
#ifndef CLOUDGI_BENCH_RSS_STAGES_H_
#define CLOUDGI_BENCH_RSS_STAGES_H_

#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

namespace cloudgi::bench {

class RssStages {
 public:
  // `split`: the stage whose first event divides before from after. Each event of `tile` before
  // it begins a tile, which ends at the next one or at the split. With `trace`, every event
  // prints on stderr the RSS then and the peak since the event before (the peak is reset at each
  // event), and an event of a stage in `detail` also what is resident by kind of mapping and the
  // heap's live and free bytes. `name` begins each line.
  RssStages(std::string name, std::string split, std::string tile, bool trace,
            std::set<std::string> detail);

  // At a progress event of `stage`; `tile` counts the tiles begun (0: before the first).
  void Event(const std::string& stage, int tile);
  // After the last event: the peak since the last reset joins its side.
  void Finish();

  // The largest peak (MiB) before the split and from it on; -1 where none was read.
  double before() const { return before_; }
  double after() const { return after_; }
  // Into `j`, over the tiles (MiB; null when there were none): "tile_start_rss_mib" and
  // "tile_start_heap_mib", the medians of the RSS and of the live heap (LiveHeapMib) at a tile's
  // first event; "tile_peak_rss_mib", the largest tile's own peak (from its first event to the
  // next tile's or the split); "tile_excess_mib", that less the median start: what the largest
  // tile adds to what the tiles start on. Within a tile each stretch between two events is
  // named by the event that begins it: "tile_peak_stage", the stretch where the largest tile
  // peaked; "tile_stage_peaks_mib", each stretch's highest peak over every tile (how near each
  // stage comes to the largest tile's); "tile_peak_stage_counts", how many tiles peaked in each.
  void TileFigures(nlohmann::json* j) const;

 private:
  std::string name_, split_, tile_;
  bool trace_;
  std::set<std::string> detail_;
  std::string last_ = "start";
  bool split_seen_ = false;
  double before_ = -1, after_ = -1;
  // A peak read within the current tile, in the stretch begun by last_.
  void TilePeak(double peak);

  std::vector<double> tile_starts_, tile_heaps_, tile_peaks_;
  std::vector<std::string> tile_peak_stages_;  // per tile: the stretch of its peak
  std::map<std::string, double> stage_peaks_;  // per stretch: its highest peak in any tile
  bool in_tile_ = false;
};

}  // namespace cloudgi::bench

#endif  // CLOUDGI_BENCH_RSS_STAGES_H_
