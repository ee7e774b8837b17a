// Seam stitching (issue 3, "Sampling and seams"): where one continuous surface is cut into two
// TEXCOORD_1 segments (a UV island border inside a model, or coplanar faces of two models that
// touch), bilinear lookups on both sides of the cut must return the same value. Detection runs
// on the CPU once per bake from the meshes; stitching runs on the CPU on the final (down-sampled,
// gutter-filled) lightmaps, which are small enough for that.
#ifndef CLOUDGI_SERVER_BAKE_SEAMS_H_
#define CLOUDGI_SERVER_BAKE_SEAMS_H_

#include <cstddef>
#include <cstdint>
#include <functional>
#include <glm/glm.hpp>
#include <vector>

#include "absl/status/statusor.h"
#include "common/lightmap.h"
#include "server/bake/bake.h"

namespace cloudgi {

// Shading normals on both sides must agree within this angle (degrees) for the cut to count as
// a continuous surface; beyond it the edge is a crease and stays sharp.
inline constexpr float kSeamMaxNormalAngleDeg = 10.0f;
// World positions match within this fraction of the larger model's bounding-box diagonal.
inline constexpr float kSeamRelativeTolerance = 1e-4f;

// One side of a seam: a segment in the TEXCOORD_1 space ([0, 1]^2, v down) of one model.
struct SeamSide {
  size_t model = 0;  // index into the scene's models in map order (= BakeOutput::lightmaps)
  glm::vec2 uv0{0.0f};
  glm::vec2 uv1{0.0f};
};

// A stretch of world-space edge seen from two sides: a.uv0 and b.uv0 are the same world point,
// as are a.uv1 and b.uv1; points in between correspond linearly.
struct SeamEdge {
  SeamSide a;
  SeamSide b;
};

struct SeamOptions {
  float max_normal_angle_deg = kSeamMaxNormalAngleDeg;
  float relative_tolerance = kSeamRelativeTolerance;
};

// Every seam of the scene, in a deterministic order (by model, then triangle). Edges whose UVs
// leave [0, 1] (not baked) are skipped. `input` must be validated; errors are its mesh
// source's (MeshOf).
absl::StatusOr<std::vector<SeamEdge>> FindSeams(const BakeInput& input,
                                                const SeamOptions& options = {});

// Bilinear lookup with clamp-to-edge addressing at `uv`, as a GPU sampler does with the
// lightmap's texel centres at ((x + 0.5) / w, (y + 0.5) / h).
glm::vec3 SampleBilinear(const Lightmap& lm, glm::vec2 uv);

struct SeamMismatch {
  int64_t samples = 0;       // matched point pairs along all seams (all channels together)
  double mean_abs_diff = 0;  // mean |sample_a - sample_b| over samples and rgb channels
  double mean_value = 0;     // mean of (sample_a + sample_b) / 2, same points and channels
};

// Walks every seam at sub-texel steps (4 per texel of the longer side) and compares the two
// sides' bilinear samples at corresponding points. `lightmaps` is indexed by SeamSide::model.
SeamMismatch MeasureSeams(const std::vector<SeamEdge>& seams,
                          const std::vector<Lightmap>& lightmaps);

// Changes the texels that the bilinear taps along the seams touch (the rows on and just
// outside each edge) as little as possible, in the least-squares sense, so that both sides'
// samples agree at every step along each seam. All seams and models are solved together, so
// texels shared by several seams (corners) stay consistent. Deterministic. Texels not touched
// by a seam keep their exact bits. `fixed` (may be null; indexed like `lightmaps`): models whose
// texels stay as they are, the others' side of each seam moving to meet them (an incremental
// bake's reused lightmaps keep their bytes).
void StitchSeams(const std::vector<SeamEdge>& seams, std::vector<Lightmap>& lightmaps,
                 const std::vector<bool>* fixed = nullptr);

// Where StitchSeamsInOrder reads and leaves the lightmaps it changes, by SeamSide::model.
struct SeamLightmapIo {
  std::function<absl::StatusOr<Lightmap>(size_t model)> load;
  std::function<absl::Status(size_t model, Lightmap lightmap)> release;
};

// StitchSeams (the same bits) holding only the lightmaps of the seams being solved, so that a
// world's lightmaps need not be in memory together. `sides[model]` is its lightmap's (width,
// height) in texels ((0, 0): not baked, its seams skipped). The seams are solved one connected
// component at a time (seams whose bilinear taps share texels), in order of the highest `rank`
// among a component's models (a tiled bake: the order of their tiles), so a model waits only
// for its neighbours' tiles. `io.load(model)` is called once, before the first component that
// needs the model's texels, and `io.release(model, lightmap)` once, after its last; models
// with no usable seam (and components of `fixed` models only) are never loaded. Errors: the
// callbacks' own, or INTERNAL when a loaded lightmap is not of its `sides`.
// `most_held` (may be null) gets the most lightmaps (and their texel bytes) held at once.
struct SeamsHeld {
  size_t lightmaps = 0;
  int64_t bytes = 0;
};
absl::Status StitchSeamsInOrder(const std::vector<SeamEdge>& seams,
                                const std::vector<glm::ivec2>& sides,
                                const std::vector<int64_t>& rank, const std::vector<bool>* fixed,
                                const SeamLightmapIo& io, SeamsHeld* most_held = nullptr);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_SEAMS_H_
