#include "client/sync_state.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "client/output_files.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {

std::string StatePath(const std::string& out_dir) {
  return (std::filesystem::path(out_dir) / ".cloudgi" / "state.json").string();
}

// The file's JSON, or a discarded value when it is missing (`missing` is then set).
nlohmann::json ReadJson(const std::string& path, bool& missing) {
  std::ifstream in(path, std::ios::binary);
  missing = !in;
  if (missing) return nlohmann::json::value_t::discarded;
  std::stringstream text;
  text << in.rdbuf();
  return nlohmann::json::parse(text.str(), nullptr, /*allow_exceptions=*/false);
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
  bool missing = false;
  const nlohmann::json j = ReadJson(path, missing);
  if (missing) return SyncState{};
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

bool IsRevisionDigest(const std::string& s) {
  return s.size() == 64 && std::all_of(s.begin(), s.end(), [](char c) {
           return absl::ascii_isdigit(c) || (c >= 'a' && c <= 'f');
         });
}

std::string TagsPath(const std::string& out_dir) {
  return (std::filesystem::path(out_dir) / ".cloudgi" / "tags.json").string();
}

absl::Status ValidateTagName(const std::string& name) {
  const bool charset = !name.empty() && std::all_of(name.begin(), name.end(), [](char c) {
    return absl::ascii_isalnum(c) || c == '.' || c == '_' || c == '-';
  });
  if (!charset) {
    return absl::InvalidArgumentError(
        absl::StrCat("tag '", name, "': a tag is one or more of A-Z a-z 0-9 . _ -"));
  }
  if (name == "HEAD" || IsRevisionDigest(absl::AsciiStrToLower(name))) {
    return absl::InvalidArgumentError(absl::StrCat(
        "tag '", name, "': HEAD and 64 hex digits name revisions, so they cannot be tags"));
  }
  return absl::OkStatus();
}

absl::StatusOr<Tags> LoadTags(const std::string& out_dir) {
  const std::string path = TagsPath(out_dir);
  bool missing = false;
  const nlohmann::json j = ReadJson(path, missing);
  if (missing) return Tags{};
  if (!j.is_object()) return absl::DataLossError(absl::StrCat(path, ": not a CloudGI tags file"));
  Tags tags;
  for (const auto& [name, revision] : j.items()) {
    if (!ValidateTagName(name).ok() || !revision.is_string() ||
        !IsRevisionDigest(revision.get<std::string>())) {
      return absl::DataLossError(absl::StrCat(path, ": bad entry for tag '", name, "'"));
    }
    tags[name] = revision.get<std::string>();
  }
  return tags;
}

absl::Status SaveTag(const std::string& out_dir, const std::string& name,
                     const std::string& revision) {
  RETURN_IF_ERROR(ValidateTagName(name));
  if (!IsRevisionDigest(revision)) {
    return absl::InvalidArgumentError(
        absl::StrCat("tag '", name, "': '", revision, "' is not a revision digest"));
  }
  ASSIGN_OR_RETURN(Tags tags, LoadTags(out_dir));
  tags[name] = revision;
  return WriteFileAtomically(TagsPath(out_dir), nlohmann::json(tags).dump(2) + "\n");
}

}  // namespace cloudgi
