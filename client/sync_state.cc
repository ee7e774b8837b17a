#include "client/sync_state.h"

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "client/output_files.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {

std::string StatePath(const std::string& out_dir) {
  return (std::filesystem::path(out_dir) / ".cloudgi" / "state.json").string();
}

absl::StatusOr<SyncState> ParseState(const nlohmann::json& j) {
  SyncState state;
  state.scene_id = j.at("scene_id").get<std::string>();
  state.server = j.at("server").get<std::string>();
  state.revision = j.at("revision").get<std::string>();
  for (const auto& [key, e] : j.at("entities").items()) {
    state.entities[key] = SyncedEntity{e.at("kind").get<int>(), e.at("id").get<std::string>(),
                                       e.at("digest").get<std::string>()};
  }
  return state;
}

}  // namespace

absl::StatusOr<SyncState> LoadSyncState(const std::string& out_dir) {
  const std::string path = StatePath(out_dir);
  std::ifstream in(path, std::ios::binary);
  if (!in) return SyncState{};
  std::stringstream text;
  text << in.rdbuf();
  const nlohmann::json j = nlohmann::json::parse(text.str(), nullptr, /*allow_exceptions=*/false);
  // The json library reports type errors by exception only; a hand-edited state must not
  // crash the client, so check the shape first.
  if (!j.is_object() || !j.contains("scene_id") || !j["scene_id"].is_string() ||
      !j.contains("server") || !j["server"].is_string() || !j.contains("revision") ||
      !j["revision"].is_string() || !j.contains("entities") || !j["entities"].is_object()) {
    return absl::DataLossError(absl::StrCat(path, ": not a CloudGI sync state"));
  }
  for (const auto& [key, e] : j["entities"].items()) {
    if (!e.is_object() || !e.contains("kind") || !e["kind"].is_number_integer() ||
        !e.contains("id") || !e["id"].is_string() || !e.contains("digest") ||
        !e["digest"].is_string()) {
      return absl::DataLossError(absl::StrCat(path, ": bad entry for entity '", key, "'"));
    }
  }
  return ParseState(j);
}

absl::Status SaveSyncState(const std::string& out_dir, const SyncState& state) {
  nlohmann::json entities = nlohmann::json::object();
  for (const auto& [key, e] : state.entities) {
    entities[key] = {{"kind", e.kind}, {"id", e.id}, {"digest", e.digest}};
  }
  const nlohmann::json j = {{"scene_id", state.scene_id},
                            {"server", state.server},
                            {"revision", state.revision},
                            {"entities", entities}};
  return WriteFileAtomically(StatePath(out_dir), j.dump(2) + "\n");
}

EntityDiff DiffEntities(const EntityDigests& current, const EntityDigests& base) {
  EntityDiff diff;
  for (const auto& [key, e] : current) {
    auto it = base.find(key);
    if (it == base.end() || it->second.digest != e.digest) diff.upserts.push_back(key);
  }
  for (const auto& [key, e] : base) {
    if (current.count(key) == 0) diff.removals.push_back(key);
  }
  return diff;
}

}  // namespace cloudgi
