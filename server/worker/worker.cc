#include "server/worker/worker.h"

#include <malloc.h>

#include <chrono>
#include <map>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "cloudgi_baker_hash.h"
#include "common/image_io.h"
#include "common/status_macros.h"
#include "server/service/convert.h"
#include "server/store/derived_cache.h"
#include "server/worker/protocol.h"

namespace cloudgi {
namespace {

constexpr int64_t kMaxJobFileBytes = 256ll << 20;
// What a serving worker keeps of the heap its last job freed (see RunWorker).
constexpr int64_t kKeptFreeHeapBytes = 256ll << 20;
constexpr int64_t kMaxMeshBlobBytes = 2ll << 30;
constexpr int64_t kMaxTextureBlobBytes = 256ll << 20;

absl::StatusOr<std::string> ReadBlobFor(const Cas& cas, const Digest& d, int64_t max_size,
                                        absl::string_view what) {
  absl::StatusOr<std::string> bytes = cas.ReadBlob(d, max_size);
  if (!bytes.ok()) {
    return absl::Status(bytes.status().code(), absl::StrCat(what, ": ", bytes.status().message()));
  }
  return bytes;
}

// Moves `memo`'s entry for `hash` (if any) into `to`; true when it did.
template <typename T>
bool TakeFrom(std::map<std::string, T>* memo, const std::string& hash,
              std::map<std::string, T>& to) {
  if (memo == nullptr) return false;
  auto node = memo->extract(hash);
  if (node.empty()) return false;
  to.insert(std::move(node));
  return true;
}

absl::Status LoadTexture(const Cas& cas, const Digest& d, absl::string_view what, BakeInput* input,
                         BlobMemo* memo) {
  if (d.empty() || input->textures.count(d.hash)) return absl::OkStatus();
  if (TakeFrom(memo ? &memo->textures : nullptr, d.hash, input->textures)) return absl::OkStatus();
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
    if (flag == "--serve") {
      args.serve = true;
      continue;
    }
    if (flag == "--derived-cache-mb" || flag == "--stream-meshes-above-mb") {
      int64_t mb = 0;
      if (i + 1 >= argc || !absl::SimpleAtoi(argv[i + 1], &mb) || mb < 0 ||
          mb > (int64_t{1} << 40)) {
        return absl::InvalidArgumentError(absl::StrCat(
            flag,
            " needs a number of MiB (0 = ", flag == "--derived-cache-mb" ? "none)" : "always)"));
      }
      (flag == "--derived-cache-mb" ? args.derived_cache_bytes : args.stream_meshes_above_bytes) =
          mb << 20;
      ++i;
      continue;
    }
    std::string* slot = flag == "--store"    ? &args.store_dir
                        : flag == "--job"    ? &args.job_file
                        : flag == "--result" ? &args.result_file
                                             : nullptr;
    if (!slot) return absl::InvalidArgumentError(absl::StrCat("unknown argument '", flag, "'"));
    if (i + 1 >= argc) return absl::InvalidArgumentError(absl::StrCat(flag, " needs a value"));
    *slot = argv[++i];
  }
  const bool named = !args.job_file.empty() && !args.result_file.empty();
  if (args.store_dir.empty() || named == args.serve) {
    return absl::InvalidArgumentError(
        "usage: cloudgi-worker --store DIR (--job FILE --result FILE | --serve) "
        "[--derived-cache-mb N] [--stream-meshes-above-mb N]");
  }
  return args;
}

int64_t BlobMemo::Bytes() const {
  int64_t bytes = 0;
  const auto add = [&bytes](const auto& v) {
    bytes += static_cast<int64_t>(v.size() * sizeof(v[0]));
  };
  for (const auto& [hash, m] : meshes) bytes += MeshBytes(m);
  for (const auto& [hash, t] : textures) add(t.rgba);
  for (const auto& [hash, lm] : lightmaps) add(lm.texels);
  if (record) {
    for (const auto& [id, m] : record->models) {
      add(m.surfels), add(m.hidden), add(m.indirect), add(m.drift);
      for (const std::vector<glm::vec3>& b : m.radiosity) add(b);
    }
  }
  return bytes;
}

absl::StatusOr<BakeInput> LoadBakeInput(const Cas& cas, const v1::WorkerJob& job, BlobMemo* memo,
                                        std::unique_ptr<MeshSource>* stream, int64_t stream_above) {
  BakeInput input;
  std::vector<v1::Entity> entities(job.entities().begin(), job.entities().end());
  ASSIGN_OR_RETURN(input.scene, EntitiesToScene(entities));
  ASSIGN_OR_RETURN(input.settings, FromProto(job.settings()));
  int64_t blob_bytes = 0;  // of the distinct meshes
  if (stream != nullptr) {
    std::map<std::string, int64_t> blobs;
    for (const auto& [id, model] : input.scene.models) blobs[model.mesh.hash] = model.mesh.size;
    for (const auto& [hash, size] : blobs) blob_bytes += size;
  }
  if (stream != nullptr && blob_bytes > stream_above) {
    // The bake sizes the cache by its plan (BakePlan::mesh_cache_bytes).
    *stream = std::make_unique<MeshSource>(
        [&cas](const Digest& d) -> absl::StatusOr<MeshData> {
          ASSIGN_OR_RETURN(const std::string bytes, cas.ReadBlob(d, kMaxMeshBlobBytes));
          return DecodeMesh(bytes, absl::StrCat("mesh blob ", d.hash));
        },
        0);
    input.mesh_source = stream->get();
  }
  if (input.mesh_source == nullptr) {
    for (const auto& [id, model] : input.scene.models) {
      if (input.meshes.count(model.mesh.hash)) continue;
      if (TakeFrom(memo ? &memo->meshes : nullptr, model.mesh.hash, input.meshes)) continue;
      const std::string what = absl::StrCat("model '", id, "' mesh '", model.name, "'");
      ASSIGN_OR_RETURN(std::string bytes, ReadBlobFor(cas, model.mesh, kMaxMeshBlobBytes, what));
      ASSIGN_OR_RETURN(MeshData mesh, DecodeMesh(bytes, what));
      input.meshes.emplace(model.mesh.hash, std::move(mesh));
    }
  }
  for (const auto& [id, mat] : input.scene.materials) {
    RETURN_IF_ERROR(LoadTexture(cas, mat.base_color_texture,
                                absl::StrCat("material '", id, "' base_color_texture"), &input,
                                memo));
    RETURN_IF_ERROR(LoadTexture(cas, mat.emissive_texture,
                                absl::StrCat("material '", id, "' emissive_texture"), &input,
                                memo));
  }
  return input;
}

SceneChanges DiffRevisions(const std::vector<v1::Entity>& before, const Scene& before_scene,
                           const std::vector<v1::Entity>& after, const Scene& after_scene) {
  struct Versions {
    v1::EntityRef ref;
    std::string before, after;  // deterministic bytes; empty = absent
  };
  std::map<std::string, Versions> by_key;
  for (const auto* list : {&before, &after}) {
    for (const v1::Entity& e : *list) {
      v1::EntityRef ref = RefOf(e);
      Versions& v = by_key[EntityKey(ref)];
      (list == &before ? v.before : v.after) = DeterministicBytes(e);
      v.ref = std::move(ref);
    }
  }
  SceneChanges changes;
  for (const auto& [key, v] : by_key) {
    if (v.before == v.after) continue;
    const v1::EntityRef& ref = v.ref;
    switch (ref.kind()) {
      case v1::EntityRef::KIND_MODEL:
        changes.models.insert(ref.id());
        break;
      case v1::EntityRef::KIND_LIGHT:
        changes.lights.insert(ref.id());
        break;
      case v1::EntityRef::KIND_MATERIAL:
        for (const Scene* s : {&before_scene, &after_scene}) {
          for (const auto& [id, model] : s->models) {
            for (const std::string& m : model.material_ids) {
              if (m == ref.id()) changes.models.insert(id);
            }
          }
        }
        break;
      default:
        changes.environment = true;
        break;
    }
  }
  return changes;
}

std::optional<BakeBase> LoadBakeBase(const Cas& cas, const v1::WorkerJob& job, const Scene& scene,
                                     std::string* why, BlobMemo* memo) {
  if (!job.has_base()) return std::nullopt;
  const v1::WorkerBase& b = job.base();
  const std::vector<v1::Entity> before(b.entities().begin(), b.entities().end());
  absl::StatusOr<Scene> before_scene = EntitiesToScene(before);
  if (!before_scene.ok()) {
    *why = absl::StrCat("base revision ", b.revision(), ": ", before_scene.status().message());
    return std::nullopt;
  }
  absl::StatusOr<BakeRecord> record;
  if (memo && memo->record && memo->record_hash == b.result().record().hash()) {
    record = *std::move(memo->record);
    memo->record.reset();
  } else {
    absl::StatusOr<std::string> bytes = cas.ReadAll(b.result().record().hash(), kMaxJobFileBytes);
    record = bytes.ok() ? DecodeBakeRecord(*bytes) : absl::StatusOr<BakeRecord>(bytes.status());
  }
  if (!record.ok()) {
    *why = absl::StrCat("bake record of revision ", b.revision(), ": ", record.status().message());
    return std::nullopt;
  }
  BakeBase base;
  base.revision = b.revision();
  base.changes =
      DiffRevisions(before, *before_scene,
                    std::vector<v1::Entity>(job.entities().begin(), job.entities().end()), scene);
  base.scene = *std::move(before_scene);
  base.record = *std::move(record);
  std::map<std::string, Digest> digests;
  for (const v1::WorkerLightmap& lm : b.result().lightmaps()) {
    digests[lm.model_id()] = FromProto(lm.digest());
  }
  const std::map<std::string, Lightmap>* held = memo ? &memo->lightmaps : nullptr;
  base.lightmap = [&cas, digests, held](const std::string& id) -> absl::StatusOr<Lightmap> {
    auto it = digests.find(id);
    if (it == digests.end()) {
      return absl::NotFoundError(absl::StrCat("model '", id, "': no lightmap in the base bake"));
    }
    if (held) {
      if (auto h = held->find(it->second.hash); h != held->end()) {
        Lightmap lm = h->second;
        lm.model_id = id;
        return lm;
      }
    }
    const std::string what = absl::StrCat("model '", id, "' base lightmap");
    ASSIGN_OR_RETURN(std::string blob, ReadBlobFor(cas, it->second, kMaxMeshBlobBytes, what));
    return DecodeLightmap(blob, id);
  };
  return base;
}

namespace {

absl::StatusOr<DerivedCache> OpenDerivedCache(const WorkerArgs& args) {
  return DerivedCache::Open(absl::StrCat(args.store_dir, "/derived"),
                            absl::StrCat(CLOUDGI_BAKER_VERSION, "+", CLOUDGI_BAKER_SOURCE_HASH),
                            args.derived_cache_bytes);
}

// Trims the derived-data cache to its bound once a job is over (a serving worker: after its end
// line, so no bake waits for the listing). Its trouble goes to stderr: progress lines now would
// be read as the next job's.
void TrimDerivedCache(const WorkerArgs& args) {
  if (args.derived_cache_bytes <= 0) return;
  absl::StatusOr<DerivedCache> cache = OpenDerivedCache(args);
  absl::Status st = cache.status();
  if (cache.ok()) st = cache->Trim().status();
  if (!st.ok()) std::fprintf(stderr, "cloudgi-worker: %s\n", st.ToString().c_str());
}

// One job: the bake of args.job_file into args.result_file, on `device` when given (a serving
// worker's job number `served`, from 1).
// `memo` (may be null): the last job's decoded blobs, replaced by this job's when it succeeds.
absl::Status RunJob(const WorkerArgs& args, WarmDevice* device, int served, std::FILE* progress_out,
                    BlobMemo* memo) {
  const auto start = std::chrono::steady_clock::now();
  ASSIGN_OR_RETURN(std::unique_ptr<Cas> cas, Cas::Open(args.store_dir));
  v1::WorkerJob job;
  {
    ASSIGN_OR_RETURN(const std::string job_bytes, ReadFile(args.job_file, kMaxJobFileBytes));
    if (!job.ParseFromString(job_bytes)) {
      return absl::InvalidArgumentError(absl::StrCat("job file '", args.job_file, "' is corrupt"));
    }
  }
  auto report = [progress_out](double fraction, absl::string_view stage, absl::string_view message,
                               int tiles_done = 0, int tiles_total = 0) {
    std::fputs(FormatProgressLine(fraction, stage, message, tiles_done, tiles_total).c_str(),
               progress_out);
    std::fflush(progress_out);
  };
  report(0.0, "load",
         absl::StrCat("reading meshes and textures",
                      served > 0 ? absl::StrCat(" (serving worker, job ", served,
                                                device ? ", warm device)" : ", no warm device)")
                                 : ""));
  std::unique_ptr<MeshSource> stream;
  ASSIGN_OR_RETURN(BakeInput input,
                   LoadBakeInput(*cas, job, memo, &stream, args.stream_meshes_above_bytes));
  if (stream) {
    report(0.0, "load",
           "meshes read from the store as the bake needs them (over --stream-meshes-above-mb)");
  }
  std::string why;
  const std::optional<BakeBase> base = LoadBakeBase(*cas, job, input.scene, &why, memo);
  if (!why.empty()) report(0.0, "load", absl::StrCat("full bake: ", why));
  // The entities are input.scene now (and the base's, base->scene); after the bake only the
  // base's result is read, for its reused lightmaps. Held through it, a full job's entities and
  // the file's bytes were 2.4 MiB of the 1 km² city's job (0.2 of the 0.06 km² city's) on top of
  // the scene.
  const v1::WorkerResult base_result = std::move(*job.mutable_base()->mutable_result());
  job = v1::WorkerJob();
  input.base = base ? &*base : nullptr;
  // Shadow maps of earlier bakes, salted with this build: a derived-data cache never decides a
  // result, so one that cannot be opened only costs renders.
  std::optional<DerivedCache> derived;
  if (args.derived_cache_bytes > 0) {
    absl::StatusOr<DerivedCache> opened = OpenDerivedCache(args);
    if (opened.ok()) {
      derived.emplace(*std::move(opened));
      input.derived = &*derived;
    } else {
      report(0.0, "load", absl::StrCat("no derived-data cache: ", opened.status().message()));
    }
  }
  // Every model in scene (id) order: the baked ones, and the base's entries of the reused ones.
  // Each baked lightmap goes into the CAS as the bake finishes it (BakeInput::lightmap_sink), so
  // the worker never holds a world's lightmaps together; a serving worker keeps them for the
  // next job only while they fit its memo (kBlobMemoBytes).
  std::map<std::string, v1::WorkerLightmap> lightmaps;
  BlobMemo next;  // this job's, for the next
  bool memo_lightmaps = memo != nullptr;
  int64_t memo_lightmap_bytes = 0;
  int32_t rebaked = 0;
  input.lightmap_sink = [&](Lightmap lm) -> absl::Status {
    ASSIGN_OR_RETURN(Digest d, cas->Put(EncodeLightmap(lm)));
    v1::WorkerLightmap& out = lightmaps[lm.model_id];
    out.set_model_id(lm.model_id);
    *out.mutable_digest() = ToProto(d);
    out.set_width(lm.width);
    out.set_height(lm.height);
    ++rebaked;
    if (memo_lightmaps) {
      memo_lightmap_bytes += static_cast<int64_t>(lm.texels.size() * sizeof(uint16_t));
      if (memo_lightmap_bytes > kBlobMemoBytes) {  // the memo would be dropped whole anyway
        memo_lightmaps = false;
        next.lightmaps.clear();
      } else {
        next.lightmaps[d.hash] = std::move(lm);
      }
    }
    return absl::OkStatus();
  };
  // The record goes into the CAS entry by entry too (BakeInput::record_sink): its bytes are
  // EncodeBakeRecord's, its digest known once the last entry is written. A serving worker keeps
  // the entries for the next job while its memo holds them.
  ASSIGN_OR_RETURN(std::unique_ptr<BlobWriter> record_writer,
                   cas->NewContentWriter(int64_t{1} << 40));  // 1 TiB: the disk is the limit
  bool memo_record = memo != nullptr;
  int64_t memo_record_bytes = 0;
  if (memo_record) next.record.emplace();
  input.record_sink = [&](const std::string& id, RecordedModel entry) -> absl::Status {
    if (record_writer->written() == 0) {
      RETURN_IF_ERROR(record_writer->Append(
          0, EncodeBakeRecordHeader(static_cast<uint32_t>(input.scene.models.size()))));
    }
    const std::string bytes = EncodeBakeRecordEntry(id, entry);
    RETURN_IF_ERROR(record_writer->Append(record_writer->written(), bytes));
    if (memo_record) {
      memo_record_bytes += static_cast<int64_t>(bytes.size());
      if (memo_record_bytes > kBlobMemoBytes) {  // the memo would be dropped whole anyway
        memo_record = false;
        next.record.reset();
      } else {
        next.record->models.emplace(id, std::move(entry));
      }
    }
    return absl::OkStatus();
  };
  ASSIGN_OR_RETURN(BakeOutput output, Bake(
                                          input,
                                          [&](const BakeProgress& p) {
                                            report(p.fraction, p.stage, p.message, p.tiles_done,
                                                   p.tiles_total);
                                          },
                                          device));
  input.lightmap_sink = nullptr;
  input.record_sink = nullptr;
  if (record_writer->written() == 0) {  // a scene of no models: the header alone
    RETURN_IF_ERROR(record_writer->Append(0, EncodeBakeRecordHeader(0)));
  }
  RETURN_IF_ERROR(record_writer->Commit());
  const Digest record = record_writer->digest();
  report(1.0, "store", "lightmaps written");
  if (derived) {
    report(1.0, "store",
           absl::StrCat("derived-data cache: ", derived->hits(), " shadow map blocks taken, ",
                        derived->misses(), " rendered"));
  }
  for (const ReusedLightmap& r : output.reused) {
    for (const v1::WorkerLightmap& lm : base_result.lightmaps()) {
      if (lm.model_id() != r.model_id) continue;
      if (memo) TakeFrom(&memo->lightmaps, lm.digest().hash(), next.lightmaps);
      v1::WorkerLightmap& out = lightmaps[r.model_id];
      out = lm;
      out.set_reused(true);
      out.set_reused_from(r.baked_in);
      out.set_reuse_bound(r.bound);
    }
  }
  v1::WorkerResult result;
  for (auto& [id, lm] : lightmaps) *result.add_lightmaps() = std::move(lm);
  *result.mutable_record() = ToProto(record);
  result.set_base_revision(output.base_revision);
  result.set_device(output.device);
  result.set_worker_job(served);
  result.set_warm_device(device != nullptr);
  result.set_models_rebaked(rebaked);
  result.set_models_reused(static_cast<int32_t>(output.reused.size()));
  for (const BakeWarning& w : output.warnings) {
    v1::WorkerWarning* out = result.add_warnings();
    out->set_entity_id(w.entity_id);
    out->set_message(w.message);
  }
  result.set_texels(output.texels);
  result.set_bake_seconds(
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  RETURN_IF_ERROR(WriteFileAtomic(args.result_file, DeterministicBytes(result)));
  if (memo) {
    next.meshes = std::move(input.meshes);
    next.textures = std::move(input.textures);
    next.record_hash = record.hash;
    *memo = next.Bytes() <= kBlobMemoBytes ? std::move(next) : BlobMemo();
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status RunWorker(WorkerArgs args, std::FILE* progress_out, std::FILE* job_in) {
  if (!args.serve) {
    const absl::Status st = RunJob(args, nullptr, 0, progress_out, nullptr);
    TrimDerivedCache(args);
    return st;
  }
  // A device that fails to open here is opened again by each Bake(), which reports why.
  std::optional<WarmDevice> device;
  if (absl::StatusOr<WarmDevice> warm = WarmDevice::Open(); warm.ok()) {
    device.emplace(*std::move(warm));
  }
  BlobMemo memo;
  for (int served = 1;; ++served) {
    for (std::string* path : {&args.job_file, &args.result_file}) {
      char line[4096];
      if (!std::fgets(line, sizeof(line), job_in)) return absl::OkStatus();  // no more jobs
      *path = line;
      while (!path->empty() && (path->back() == '\n' || path->back() == '\r')) path->pop_back();
    }
    const absl::Status st = RunJob(args, device ? &*device : nullptr, served, progress_out, &memo);
    std::fputs(FormatEndOfJobLine(st).c_str(), progress_out);
    std::fflush(progress_out);
    TrimDerivedCache(args);
    // The heap the job freed stays for the next one up to kKeptFreeHeapBytes: given back, it
    // would be faulted in again page by page (a large share of a small incremental bake).
    if (static_cast<int64_t>(mallinfo2().fordblks) > kKeptFreeHeapBytes) malloc_trim(0);
  }
}

}  // namespace cloudgi
