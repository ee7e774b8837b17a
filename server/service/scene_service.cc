#include "server/service/scene_service.h"

#include <ctime>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/status_macros.h"
#include "server/service/convert.h"
#include "server/service/grpc_status.h"

namespace cloudgi {
namespace {

absl::Status ValidateSceneId(const std::string& id) {
  if (id.empty() || id.size() > 256) {
    return absl::InvalidArgumentError(absl::StrCat("scene id '", id, "' must be 1..256 bytes"));
  }
  for (unsigned char c : id) {
    if (c < 0x20 || c == 0x7f) {
      return absl::InvalidArgumentError("scene id contains a control character");
    }
  }
  return absl::OkStatus();
}

// The head's manifest, or an empty one for a new scene; checks the patch's base against it.
absl::StatusOr<Manifest> BaseManifest(Store* store, const v1::ScenePatch& patch,
                                      std::string* head_out) {
  ASSIGN_OR_RETURN(std::optional<std::string> head, store->db().Head(patch.scene_id()));
  const std::string head_str = head.value_or("");
  if (patch.base_revision() != head_str) {
    return absl::AbortedError(absl::StrCat(
        "scene '", patch.scene_id(), "': base revision ",
        patch.base_revision().empty() ? "(none)" : patch.base_revision(), " is not the head ",
        head_str.empty() ? "(none: the scene does not exist)" : head_str));
  }
  *head_out = head_str;
  if (!head) return Manifest();
  return store->LoadManifest(patch.scene_id(), *head);
}

}  // namespace

absl::Status SceneCore::CheckBlobs(const v1::ScenePatch& patch, v1::ApplyPatchResponse* resp) {
  std::set<Digest> missing;
  for (const v1::Entity& e : patch.upserts()) {
    for (const Digest& d : BlobsOf(e)) {
      if (!store_->cas().Has(d)) missing.insert(d);
    }
  }
  if (missing.empty()) return absl::OkStatus();
  std::vector<std::string> names;
  for (const Digest& d : missing) {
    *resp->add_missing_blobs() = ToProto(d);
    names.push_back(d.ToString());
  }
  absl::Status st = absl::FailedPreconditionError(
      absl::StrCat("scene '", patch.scene_id(), "': ", missing.size(),
                   " referenced blob(s) not uploaded: ", absl::StrJoin(names, ", ")));
  st.SetPayload(kDetailsPayloadUrl, absl::Cord(resp->SerializeAsString()));
  return st;
}

absl::Status SceneCore::ApplyRemovals(const v1::ScenePatch& patch, Manifest* manifest,
                                      int* changed) {
  for (const v1::EntityRef& ref : patch.removals()) {
    const std::string key = EntityKey(ref);
    if (ref.kind() == v1::EntityRef::KIND_UNSPECIFIED || manifest->erase(key) == 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("scene '", patch.scene_id(), "': removal of unknown entity '", key, "'"));
    }
    ++*changed;
  }
  return absl::OkStatus();
}

absl::StatusOr<v1::ApplyPatchResponse> SceneCore::ApplyPatch(const v1::ScenePatch& patch) {
  RETURN_IF_ERROR(ValidateSceneId(patch.scene_id()));
  if (patch.upserts_size() + patch.removals_size() > kMaxEntitiesPerPatch) {
    return absl::InvalidArgumentError(absl::StrCat("scene '", patch.scene_id(), "': more than ",
                                                   kMaxEntitiesPerPatch, " entities in a patch"));
  }
  std::string head;
  ASSIGN_OR_RETURN(Manifest manifest, BaseManifest(store_, patch, &head));
  // Validate everything before touching the store: a rejected patch leaves no trace.
  std::set<std::string> upserted;
  for (const v1::Entity& e : patch.upserts()) {
    RETURN_IF_ERROR(ValidateEntity(e));
    const std::string key = EntityKey(RefOf(e));
    if (!upserted.insert(key).second) {
      return absl::InvalidArgumentError(
          absl::StrCat("scene '", patch.scene_id(), "': entity '", key, "' upserted twice"));
    }
  }
  int changed = 0;
  RETURN_IF_ERROR(ApplyRemovals(patch, &manifest, &changed));
  for (const v1::EntityRef& ref : patch.removals()) {
    if (upserted.count(EntityKey(ref))) {
      return absl::InvalidArgumentError(absl::StrCat("scene '", patch.scene_id(), "': entity '",
                                                     EntityKey(ref), "' upserted and removed"));
    }
  }
  v1::ApplyPatchResponse resp;
  RETURN_IF_ERROR(CheckBlobs(patch, &resp));
  for (const v1::Entity& e : patch.upserts()) {
    const std::string bytes = DeterministicBytes(e);
    ASSIGN_OR_RETURN(Digest d, store_->cas().Put(bytes));
    std::string& slot = manifest[EntityKey(RefOf(e))];
    if (slot != d.hash) ++changed;
    slot = d.hash;
  }
  ASSIGN_OR_RETURN(Digest manifest_blob, store_->cas().Put(EncodeManifest(manifest)));
  resp.set_revision(manifest_blob.hash);
  resp.set_entities_changed(changed);
  if (manifest_blob.hash == head) return resp;  // nothing changed: the head stays
  RevisionRecord rec{patch.scene_id(), manifest_blob.hash, head, manifest_blob,
                     static_cast<double>(std::time(nullptr))};
  RETURN_IF_ERROR(store_->db().CommitRevision(rec));
  return resp;
}

absl::StatusOr<v1::GetSceneResponse> SceneCore::GetScene(const v1::GetSceneRequest& req) {
  RETURN_IF_ERROR(ValidateSceneId(req.scene_id()));
  std::string revision = req.revision();
  if (revision.empty()) {
    ASSIGN_OR_RETURN(std::optional<std::string> head, store_->db().Head(req.scene_id()));
    if (!head) return absl::NotFoundError(absl::StrCat("scene '", req.scene_id(), "' not found"));
    revision = *head;
  }
  ASSIGN_OR_RETURN(Manifest manifest, store_->LoadManifest(req.scene_id(), revision));
  v1::GetSceneResponse resp;
  resp.set_scene_id(req.scene_id());
  resp.set_revision(revision);
  for (const auto& [key, hash] : manifest) {
    ASSIGN_OR_RETURN(std::string bytes, store_->cas().ReadAll(hash, kMaxEntityBytes));
    v1::Entity e;
    if (!e.ParseFromString(bytes)) {
      return absl::DataLossError(absl::StrCat("entity '", key, "' blob ", hash, " is corrupt"));
    }
    v1::EntityDigest* ed = resp.add_entities();
    *ed->mutable_ref() = RefOf(e);
    ed->set_digest(hash);
  }
  return resp;
}

absl::StatusOr<std::vector<v1::Entity>> SceneCore::LoadEntities(const std::string& scene_id,
                                                                const std::string& revision) {
  ASSIGN_OR_RETURN(Manifest manifest, store_->LoadManifest(scene_id, revision));
  std::vector<v1::Entity> out;
  out.reserve(manifest.size());
  for (const auto& [key, hash] : manifest) {
    ASSIGN_OR_RETURN(std::string bytes, store_->cas().ReadAll(hash, kMaxEntityBytes));
    v1::Entity& e = out.emplace_back();
    if (!e.ParseFromString(bytes)) {
      return absl::DataLossError(absl::StrCat("entity '", key, "' blob ", hash, " is corrupt"));
    }
  }
  return out;
}

grpc::Status SceneServiceImpl::ApplyPatch(grpc::ServerContext*, const v1::ScenePatch* req,
                                          v1::ApplyPatchResponse* resp) {
  absl::StatusOr<v1::ApplyPatchResponse> r = core_->ApplyPatch(*req);
  if (r.ok()) *resp = *std::move(r);
  return ToGrpcStatus(r.status());
}

grpc::Status SceneServiceImpl::GetScene(grpc::ServerContext*, const v1::GetSceneRequest* req,
                                        v1::GetSceneResponse* resp) {
  absl::StatusOr<v1::GetSceneResponse> r = core_->GetScene(*req);
  if (r.ok()) *resp = *std::move(r);
  return ToGrpcStatus(r.status());
}

}  // namespace cloudgi
