// Freed heap back to the kernel between the stages of a tiled bake (docs/tiles.md).
#ifndef CLOUDGI_SERVER_BAKE_FREE_HEAP_H_
#define CLOUDGI_SERVER_BAKE_FREE_HEAP_H_

#include <malloc.h>
#include <unistd.h>

#include <atomic>
#include <cstddef>
#include <cstdio>

namespace cloudgi {

// Gives the heap's free pages back to the kernel (glibc keeps them resident). Between the
// stages of a tiled bake, each stage frees its surfels, octrees, gather buffers or shadow maps in
// a heap that the records made meanwhile have fragmented; without this the next stage's peak
// stacks on pages nothing uses (measured at 1 km²: a peak of 227 MiB against 242, docs/tiles.md).
// Tiled bakes only: in a warm server's large heap each call costs more than it gives (an
// incremental bake of bench_minpatch took 0.74 s with it, 0.56 s without). glibc-specific.
inline void ReturnFreeHeap(bool tiled) {
  if (tiled) malloc_trim(0);
}

// Between the models of a tiled bake the heap is given back only once the process has grown by
// this much since it was last given back here. Each model's bake (its G-buffer, masks, lamp maps
// and read-backs; or its surfels' rasters) frees blocks that later, differently sized blocks do
// not fit, so the pages under them stay resident and the base under the next model's peak
// creeps: an interior tile of the 1 km² city rose 7.2 MiB over its 37 models with its live heap
// flat (a corner tile of the 0.06 km² city 3.0 over 75). A trim before every model took the
// 1 km² bake from 46 to 65 s (each model's pages faulted in again). After 3 MiB of growth,
// bench_tiles' cases from a store interleaved with never and 5 MiB: the 1 km² peaks 154.6 / 154.5
// MiB against 158.2 / 157.3 and 156.1 / 156.6, for 2.7–6.5 s more kernel time; the 0.06 km²
// peaks 147.5 / 147.7 / 148.0 against 149.2 / 148.6 / 150.3 (docs/tiles.md).
inline constexpr size_t kRegrowthTrimBytes = size_t{3} << 20;

// The process's resident bytes (/proc/self/statm); 0 when unreadable.
inline size_t ResidentBytes() {
  long pages = 0, resident = 0;
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  if (f == nullptr) return 0;
  if (std::fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
  std::fclose(f);
  return static_cast<size_t>(resident) * static_cast<size_t>(sysconf(_SC_PAGESIZE));
}

// ReturnFreeHeap once the process has grown by kRegrowthTrimBytes since the last time this gave
// the heap back (or since its smallest size after that): the mark is the process's, as the heap
// and the resident memory are. Tiled bakes only, as ReturnFreeHeap.
inline void ReturnFreeHeapIfGrown(bool tiled) {
  static std::atomic<size_t> mark{0};
  if (!tiled) return;
  const size_t now = ResidentBytes();
  if (now == 0) return;
  if (now > mark.load() + kRegrowthTrimBytes) {
    malloc_trim(0);
    mark.store(ResidentBytes());
  } else if (now < mark.load()) {
    mark.store(now);
  }
}

// From this size up, a block that the heap's free space cannot hold gets pages of its own,
// unmapped when it is freed, rather than growing the heap. glibc's default threshold starts at
// 128 KiB and rises to the largest block freed (up to 32 MiB), so in a long bake the G-buffers'
// read-backs and the rasters of every model grew the heap, between the long-lived blocks made
// meanwhile, and the freed space stayed resident where the next, larger block did not fit: an
// interior tile of the 1 km² city ended making its surfels with 12.5 MiB more resident heap
// than at its start, 1.9 of it live; a tile of the 0.06 km² city (which makes few new models'
// surfels after its first) 5.2, 1.6 of it live. bench_tiles' 1 km² case, two runs of each
// interleaved: the default 162.7 / 164.0 MiB in 62.5 / 62.0 s (11.7 / 11.3 s of it in the
// kernel); 512 KiB 158.6 / 158.5 MiB in 60.9 / 60.1 s (13.6 / 12.7); 256 KiB 157.2 / 157.5 MiB
// but 66.9 / 67.5 s (16.0 / 16.1: every block faulted in afresh). The 0.06 km² case: 150.4 /
// 150.2, 144.5 / 147.0 and 144.4 / 144.8 MiB.
inline constexpr size_t kOwnPagesBlockBytes = size_t{512} << 10;

// Fixes that threshold for a tiled bake. It is the process's setting from then on, which is
// what a bake's worker process (design §5) wants; glibc-specific.
inline void GiveLargeBlocksOwnPages(bool tiled) {
  if (tiled) mallopt(M_MMAP_THRESHOLD, static_cast<int>(kOwnPagesBlockBytes));
}

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_FREE_HEAP_H_
