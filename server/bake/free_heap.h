// Freed heap back to the kernel between the stages of a tiled bake (docs/tiles.md).
#ifndef CLOUDGI_SERVER_BAKE_FREE_HEAP_H_
#define CLOUDGI_SERVER_BAKE_FREE_HEAP_H_

#include <malloc.h>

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

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_FREE_HEAP_H_
