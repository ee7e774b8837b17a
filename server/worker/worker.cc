#include "server/worker/worker.h"

#include <chrono>

#include "absl/strings/str_cat.h"
#include "common/image_io.h"
#include "common/status_macros.h"
#include "server/service/convert.h"
#include "server/worker/protocol.h"

namespace cloudgi {
namespace {

constexpr int64_t kMaxJobFileBytes = 256ll << 20;
constexpr int64_t kMaxMeshBlobBytes = 2ll << 30;
constexpr int64_t kMaxTextureBlobBytes = 256ll << 20;

absl::StatusOr<std::string> ReadBlobFor(const Cas& cas, const Digest& d, int64_t max_size,
                                        absl::string_view what) {
  absl::StatusOr<std::string> bytes = cas.ReadAll(d.hash, max_size);
  if (!bytes.ok()) {
    return absl::Status(bytes.status().code(), absl::StrCat(what, ": ", bytes.status().message()));
  }
  if (static_cast<int64_t>(bytes->size()) != d.size) {
    return absl::DataLossError(absl::StrCat(what, ": blob ", d.hash, " has ", bytes->size(),
                                            " bytes, the reference says ", d.size));
  }
  return bytes;
}

absl::Status LoadTexture(const Cas& cas, const Digest& d, absl::string_view what,
                         BakeInput* input) {
  if (d.empty() || input->textures.count(d.hash)) return absl::OkStatus();
  ASSIGN_OR_RETURN(std::string bytes, ReadBlobFor(cas, d, kMaxTextureBlobBytes, what));
  ASSIGN_OR_RETURN(Image8 image, DecodeTexture(bytes, what));
  input->textures.emplace(d.hash, std::move(image));
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<WorkerArgs> ParseWorkerArgs(int argc, char** argv) {
  WorkerArgs args;
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    std::string* slot = flag == "--store"    ? &args.store_dir
                        : flag == "--job"    ? &args.job_file
                        : flag == "--result" ? &args.result_file
                                             : nullptr;
    if (!slot) return absl::InvalidArgumentError(absl::StrCat("unknown argument '", flag, "'"));
    if (i + 1 >= argc) return absl::InvalidArgumentError(absl::StrCat(flag, " needs a value"));
    *slot = argv[++i];
  }
  if (args.store_dir.empty() || args.job_file.empty() || args.result_file.empty()) {
    return absl::InvalidArgumentError("usage: cloudgi-worker --store DIR --job FILE --result FILE");
  }
  return args;
}

absl::StatusOr<BakeInput> LoadBakeInput(const Cas& cas, const v1::WorkerJob& job) {
  BakeInput input;
  std::vector<v1::Entity> entities(job.entities().begin(), job.entities().end());
  ASSIGN_OR_RETURN(input.scene, EntitiesToScene(entities));
  ASSIGN_OR_RETURN(input.settings, FromProto(job.settings()));
  for (const auto& [id, model] : input.scene.models) {
    if (input.meshes.count(model.mesh.hash)) continue;
    const std::string what = absl::StrCat("model '", id, "' mesh '", model.name, "'");
    ASSIGN_OR_RETURN(std::string bytes, ReadBlobFor(cas, model.mesh, kMaxMeshBlobBytes, what));
    ASSIGN_OR_RETURN(MeshData mesh, DecodeMesh(bytes, what));
    input.meshes.emplace(model.mesh.hash, std::move(mesh));
  }
  for (const auto& [id, mat] : input.scene.materials) {
    RETURN_IF_ERROR(LoadTexture(cas, mat.base_color_texture,
                                absl::StrCat("material '", id, "' base_color_texture"), &input));
    RETURN_IF_ERROR(LoadTexture(cas, mat.emissive_texture,
                                absl::StrCat("material '", id, "' emissive_texture"), &input));
  }
  return input;
}

absl::Status RunWorker(const WorkerArgs& args, std::FILE* progress_out) {
  const auto start = std::chrono::steady_clock::now();
  ASSIGN_OR_RETURN(std::unique_ptr<Cas> cas, Cas::Open(args.store_dir));
  ASSIGN_OR_RETURN(std::string job_bytes, ReadFile(args.job_file, kMaxJobFileBytes));
  v1::WorkerJob job;
  if (!job.ParseFromString(job_bytes)) {
    return absl::InvalidArgumentError(absl::StrCat("job file '", args.job_file, "' is corrupt"));
  }
  auto report = [progress_out](double fraction, absl::string_view stage, absl::string_view message,
                               int tiles_done = 0, int tiles_total = 0) {
    std::fputs(FormatProgressLine(fraction, stage, message, tiles_done, tiles_total).c_str(),
               progress_out);
    std::fflush(progress_out);
  };
  report(0.0, "load", "reading meshes and textures");
  ASSIGN_OR_RETURN(BakeInput input, LoadBakeInput(*cas, job));
  ASSIGN_OR_RETURN(BakeOutput output, Bake(input, [&](const BakeProgress& p) {
                     report(p.fraction, p.stage, p.message, p.tiles_done, p.tiles_total);
                   }));
  report(1.0, "store", "writing lightmaps");
  v1::WorkerResult result;
  for (const Lightmap& lm : output.lightmaps) {
    ASSIGN_OR_RETURN(Digest d, cas->Put(EncodeLightmap(lm)));
    v1::WorkerLightmap* out = result.add_lightmaps();
    out->set_model_id(lm.model_id);
    *out->mutable_digest() = ToProto(d);
    out->set_width(lm.width);
    out->set_height(lm.height);
  }
  for (const BakeWarning& w : output.warnings) {
    v1::WorkerWarning* out = result.add_warnings();
    out->set_entity_id(w.entity_id);
    out->set_message(w.message);
  }
  result.set_texels(output.texels);
  result.set_bake_seconds(
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  return WriteFileAtomic(args.result_file, DeterministicBytes(result));
}

}  // namespace cloudgi
