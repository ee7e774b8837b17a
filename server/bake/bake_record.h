// What a bake leaves for the next, incremental one (server/bake/incremental.h), and what that
// one is given of it. Plain structs: the worker stores the record in the CAS beside the result.
#ifndef CLOUDGI_SERVER_BAKE_BAKE_RECORD_H_
#define CLOUDGI_SERVER_BAKE_BAKE_RECORD_H_

#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/lightmap.h"
#include "common/scene.h"
#include "server/bake/lights.h"
#include "server/bake/octree/surfel.h"

namespace cloudgi {

// One model as a bake left it.
struct RecordedModel {
  Bounds bounds;               // world, m
  double mean_irradiance = 0;  // lux: π × the mean over its lightmap texels of the largest channel
  double reuse_bound = 0;      // relative ΔE bound accumulated since its lightmap was baked
  std::string baked_in;        // revision whose bake made its lightmap; "" = the record's own
  // Final-resolution surfels in raster order, so that a re-baked model's surfels pair up with
  // its earlier ones; `hidden` marks those inside closed geometry (seen by nobody: no source).
  std::vector<Surfel> surfels;
  std::vector<uint8_t> hidden;
  std::vector<std::vector<glm::vec3>> radiosity;  // [bounce − 1][surfel]: B seen, lm/m²
  std::vector<glm::vec3> indirect;                // E_indirect per surfel (lux): the lightmap's
  std::vector<float> drift;  // per surfel: relative bound accumulated since it was gathered
};

struct BakeRecord {
  std::map<std::string, RecordedModel> models;  // by model id
};

// A versioned little-endian binary blob (the CAS holds it beside the bake's result).
std::string EncodeBakeRecord(const BakeRecord& record);
// The same bytes in pieces, for a record written as it is made: the header of a record of
// `models` entries, then each entry's bytes in id order (the record's map order).
std::string EncodeBakeRecordHeader(uint32_t models);
std::string EncodeBakeRecordEntry(const std::string& id, const RecordedModel& m);
absl::StatusOr<BakeRecord> DecodeBakeRecord(absl::string_view bytes);

// The entities that differ between the base revision and this one (the worker diffs them).
struct SceneChanges {
  // Models added, removed or edited (mesh, transform, lightmap settings, or a material they use
  // in either revision).
  std::set<std::string> models;
  std::set<std::string> lights;  // added, removed or edited
  bool environment = false;
};

// The earlier bake an incremental bake starts from.
struct BakeBase {
  std::string revision;
  Scene scene;  // the base revision's entities (its lights' old versions)
  BakeRecord record;
  SceneChanges changes;
  // The base bake's lightmap of a model (read only for the seam neighbours of re-baked models).
  std::function<absl::StatusOr<Lightmap>(const std::string& model_id)> lightmap;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_BAKE_RECORD_H_
