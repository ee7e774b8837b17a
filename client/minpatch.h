// `cloudgi minpatch` (docs/minpatch.md): what a build pipeline ships when a scene changes, the
// lightmaps that differ between the bakes of two revisions. The patch folder holds
//   lightmaps/<file-safe model id>.exr   every model added or changed since --from
//   manifest_delta.json                  {scene_id, from, to, added, changed, removed}
//   summary.json                         {from, to, models_rebaked, models_reused, ...}
// and nothing else; it is written beside itself and renamed into place.
#ifndef CLOUDGI_CLIENT_MINPATCH_H_
#define CLOUDGI_CLIENT_MINPATCH_H_

#include <map>
#include <string>
#include <vector>

#include "client/cli.h"

namespace cloudgi {

struct PatchDelta {
  struct Added {
    std::string model_id, file, digest;
  };
  struct Changed {
    std::string model_id, file, from_digest, to_digest;
  };
  struct Removed {
    std::string model_id, digest;
  };
  std::vector<Added> added;  // each list sorted by model id
  std::vector<Changed> changed;
  std::vector<Removed> removed;
  bool empty() const { return added.empty() && changed.empty() && removed.empty(); }
};

// model id -> lightmap digest hash of each revision's bake. Files ("lightmaps/<stem>.exr") are
// named as `cloudgi bake` names the `to` revision's lightmaps.
PatchDelta DiffBakes(const std::map<std::string, std::string>& from,
                     const std::map<std::string, std::string>& to);

// Runs `cloudgi minpatch`: kExitOk (or, with --detailed-exitcode, kExitOk for an empty patch
// and kExitPatchNotEmpty otherwise), or kExitFailure with one line on stderr.
int RunMinpatch(const MinpatchCommand& cmd);

}  // namespace cloudgi

#endif  // CLOUDGI_CLIENT_MINPATCH_H_
