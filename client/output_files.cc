#include "client/output_files.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <system_error>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/image_files.h"
#include "common/image_io.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace fs = std::filesystem;
namespace {

constexpr char kManifestName[] = "lightmaps.json";

// A temp name in the same folder (so the rename is atomic) that keeps the extension, because
// OpenImageIO picks the file format from it.
std::string TempPathFor(const std::string& path) {
  const fs::path p(path);
  return (p.parent_path() / absl::StrCat(".tmp-", getpid(), "-", p.filename().string())).string();
}

absl::Status CreateParent(const std::string& path) {
  std::error_code ec;
  const fs::path parent = fs::path(path).parent_path();
  if (!parent.empty()) fs::create_directories(parent, ec);
  if (ec) return absl::InternalError(absl::StrCat(parent.string(), ": ", ec.message()));
  return absl::OkStatus();
}

absl::Status RenameOver(const std::string& from, const std::string& to) {
  std::error_code ec;
  fs::rename(from, to, ec);
  if (ec) {
    fs::remove(from, ec);
    return absl::InternalError(absl::StrCat(to, ": cannot replace: ", ec.message()));
  }
  return absl::OkStatus();
}

bool IsString(const nlohmann::json& j, const char* key) {
  return j.contains(key) && j[key].is_string();
}
bool IsInt(const nlohmann::json& j, const char* key) {
  return j.contains(key) && j[key].is_number_integer();
}
bool IsNumber(const nlohmann::json& j, const char* key) {
  return j.contains(key) && j[key].is_number();
}

absl::StatusOr<Manifest> ParseManifest(const nlohmann::json& j, const std::string& path) {
  if (!j.is_object() || !IsString(j, "scene_id") || !IsString(j, "revision") ||
      !j.contains("models") || !j["models"].is_array()) {
    return absl::DataLossError(absl::StrCat(path, ": not a CloudGI lightmap manifest"));
  }
  Manifest m;
  m.scene_id = j["scene_id"].get<std::string>();
  m.revision = j["revision"].get<std::string>();
  for (const auto& e : j["models"]) {
    if (!e.is_object() || !IsString(e, "id") || !IsString(e, "file") || !IsInt(e, "width") ||
        !IsInt(e, "height") || !IsString(e, "digest")) {
      return absl::DataLossError(absl::StrCat(path, ": malformed model entry"));
    }
    ManifestEntry& entry = m.models.emplace_back(ManifestEntry{
        e["id"].get<std::string>(), e["file"].get<std::string>(), e["width"].get<int>(),
        e["height"].get<int>(), e["digest"].get<std::string>()});
    if (e.contains("reused_from")) {
      if (!IsString(e, "reused_from") || !IsNumber(e, "reuse_bound")) {
        return absl::DataLossError(
            absl::StrCat(path, ": model '", entry.model_id, "': malformed reuse keys"));
      }
      entry.reused_from = e["reused_from"].get<std::string>();
      entry.reuse_bound = e["reuse_bound"].get<double>();
    }
  }
  // Optional: manifests from before incremental bakes lack them.
  if (IsString(j, "base_revision")) m.base_revision = j["base_revision"].get<std::string>();
  if (IsInt(j, "models_rebaked")) m.models_rebaked = j["models_rebaked"].get<int>();
  if (IsInt(j, "models_reused")) m.models_reused = j["models_reused"].get<int>();
  if (j.contains("warnings") && j["warnings"].is_array()) {
    for (const auto& w : j["warnings"]) {
      if (IsString(w, "entity") && IsString(w, "message")) {
        m.warnings.push_back({w["entity"].get<std::string>(), w["message"].get<std::string>()});
      }
    }
  }
  return m;
}

}  // namespace

absl::Status WriteFileAtomically(const std::string& path, const std::string& bytes) {
  RETURN_IF_ERROR(CreateParent(path));
  const std::string tmp = TempPathFor(path);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) {
      std::error_code ec;
      fs::remove(tmp, ec);
      return absl::InternalError(absl::StrCat(path, ": write failed"));
    }
  }
  return RenameOver(tmp, path);
}

absl::Status WriteLightmapExrAtomically(const Lightmap& lm, const std::string& path) {
  RETURN_IF_ERROR(CreateParent(path));
  const std::string tmp = TempPathFor(path);
  absl::Status st = WriteLightmapExr(lm, tmp);
  if (!st.ok()) {
    std::error_code ec;
    fs::remove(tmp, ec);
    return st;
  }
  return RenameOver(tmp, path);
}

absl::Status WriteManifest(const std::string& out_dir, const Manifest& manifest) {
  nlohmann::json models = nlohmann::json::array();
  for (const ManifestEntry& e : manifest.models) {
    nlohmann::json& m = models.emplace_back(nlohmann::json{{"id", e.model_id},
                                                           {"file", e.file},
                                                           {"width", e.width},
                                                           {"height", e.height},
                                                           {"uv_set", kLightmapUvSet},
                                                           {"digest", e.digest},
                                                           {"units", kLightmapUnits}});
    if (!e.reused_from.empty()) {
      m["reused_from"] = e.reused_from;
      m["reuse_bound"] = e.reuse_bound;
    }
  }
  nlohmann::json warnings = nlohmann::json::array();
  for (const ManifestWarning& w : manifest.warnings) {
    warnings.push_back({{"entity", w.entity_id}, {"message", w.message}});
  }
  const nlohmann::json j = {{"scene_id", manifest.scene_id},
                            {"revision", manifest.revision},
                            {"base_revision", manifest.base_revision},
                            {"models_rebaked", manifest.models_rebaked},
                            {"models_reused", manifest.models_reused},
                            {"models", models},
                            {"warnings", warnings}};
  return WriteFileAtomically((fs::path(out_dir) / kManifestName).string(), j.dump(2) + "\n");
}

absl::StatusOr<Manifest> ReadManifest(const std::string& out_dir) {
  const std::string path = (fs::path(out_dir) / kManifestName).string();
  std::ifstream in(path, std::ios::binary);
  if (!in) return Manifest{};
  std::stringstream text;
  text << in.rdbuf();
  return ParseManifest(nlohmann::json::parse(text.str(), nullptr, false), path);
}

std::map<std::string, ExistingLightmap> VerifiedLightmaps(const std::string& out_dir,
                                                          const Manifest& manifest) {
  // One slot per manifest entry, filled by the threads (each EXR is read and hashed alone).
  std::vector<std::optional<ExistingLightmap>> found(manifest.models.size());
  ForEachInParallel(manifest.models.size(), [&](size_t i) {
    const ManifestEntry& e = manifest.models[i];
    if (!IsOutputFile(e.file)) return;
    absl::StatusOr<Lightmap> lm = ReadLightmapExr((fs::path(out_dir) / e.file).string());
    if (!lm.ok()) return;
    lm->model_id = e.model_id;
    const Digest digest = LightmapDigest(*lm);
    if (digest.hash != e.digest) return;
    found[i] = ExistingLightmap{e.file, *std::move(lm), digest};
  });
  std::map<std::string, ExistingLightmap> out;
  for (size_t i = 0; i < found.size(); ++i) {
    if (found[i]) out[manifest.models[i].model_id] = *std::move(found[i]);
  }
  return out;
}

bool IsOutputFile(const std::string& file) {
  // The manifest is ours, but may have been edited: nothing outside the output folder.
  return !file.empty() && !fs::path(file).is_absolute() && file.find("..") == std::string::npos;
}

void ForEachInParallel(size_t n, const std::function<void(size_t)>& fn) {
  const size_t threads =
      std::min<size_t>(n, std::clamp<size_t>(std::thread::hardware_concurrency(), 1, 8));
  std::atomic<size_t> next{0};
  const auto run = [&] {
    for (size_t i = next++; i < n; i = next++) fn(i);
  };
  std::vector<std::thread> pool;
  for (size_t t = 1; t < threads; ++t) pool.emplace_back(run);
  run();
  for (std::thread& t : pool) t.join();
}

}  // namespace cloudgi
