// Client::Sync: scene -> entities -> the smallest patch against the last synced revision.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <set>

#include "absl/strings/str_cat.h"
#include "client/client.h"
#include "common/status_macros.h"
#include "server/service/convert.h"

namespace cloudgi {
namespace {

constexpr size_t kChunkBytes = size_t{1} << 20;  // the protocol's chunk limit (design §3)
constexpr auto kUnaryDeadline = std::chrono::seconds(120);
constexpr auto kUploadDeadline = std::chrono::seconds(900);

void SetDeadline(grpc::ClientContext& ctx, std::chrono::seconds d) {
  ctx.set_deadline(std::chrono::system_clock::now() + d);
}

// The sync's wire bytes (SyncResult, MessageBytes).
void CountSent(const google::protobuf::Message& m, SyncResult* counted) {
  if (counted == nullptr) return;
  const auto n = static_cast<int64_t>(m.ByteSizeLong());
  counted->request_bytes += n;
  counted->request_bytes_by_message[m.GetDescriptor()->name()] += n;
}
void CountReceived(const google::protobuf::Message& m, SyncResult* counted) {
  if (counted != nullptr) counted->response_bytes += static_cast<int64_t>(m.ByteSizeLong());
}

// The scene's entities by key, plus the digest view of them that the state stores.
struct CurrentScene {
  std::map<std::string, v1::Entity> entities;
  EntityDigests digests;
  std::vector<Digest> blobs;  // every referenced blob, deduplicated, sorted
};

CurrentScene Current(const ImportedScene& scene) {
  CurrentScene cur;
  std::set<Digest> blobs;
  for (v1::Entity& e : SceneToEntities(scene.scene)) {
    const v1::EntityRef ref = RefOf(e);
    const std::string key = EntityKey(ref);
    cur.digests[key] = SyncedEntity{static_cast<int>(ref.kind()), ref.id(), EntityDigest(e)};
    for (const Digest& d : BlobsOf(e)) {
      if (!d.empty()) blobs.insert(d);
    }
    cur.entities[key] = std::move(e);
  }
  cur.blobs.assign(blobs.begin(), blobs.end());
  return cur;
}

v1::ScenePatch MakePatch(const std::string& scene_id, const std::string& base_revision,
                         const CurrentScene& cur, const EntityDigests& base) {
  const EntityDiff diff = DiffEntities(cur.digests, base);
  v1::ScenePatch patch;
  patch.set_scene_id(scene_id);
  patch.set_base_revision(base_revision);
  for (const std::string& key : diff.upserts) *patch.add_upserts() = cur.entities.at(key);
  for (const std::string& key : diff.removals) {
    v1::EntityRef* ref = patch.add_removals();
    ref->set_kind(static_cast<v1::EntityRef::Kind>(base.at(key).kind));
    ref->set_id(base.at(key).id);
  }
  return patch;
}

}  // namespace

absl::Status FromGrpc(const grpc::Status& s, absl::string_view what) {
  if (s.ok()) return absl::OkStatus();
  return absl::Status(static_cast<absl::StatusCode>(s.error_code()),
                      absl::StrCat(what, ": ", s.error_message()));
}

Client::Client(std::shared_ptr<grpc::Channel> channel, std::string server_identity)
    : identity_(std::move(server_identity)),
      blobs_(v1::BlobService::NewStub(channel)),
      scenes_(v1::SceneService::NewStub(channel)),
      bakes_(v1::BakeService::NewStub(channel)) {}

std::set<std::string> SceneRevision::ModelIds() const {
  std::set<std::string> ids;
  for (const auto& [key, e] : entities) {
    if (e.kind == v1::EntityRef::KIND_MODEL) ids.insert(e.id);
  }
  return ids;
}

absl::StatusOr<SceneRevision> Client::GetScene(const std::string& scene_id,
                                               const std::string& revision) {
  return FetchScene(scene_id, revision, nullptr);
}

absl::StatusOr<SceneRevision> Client::FetchScene(const std::string& scene_id,
                                                 const std::string& revision, SyncResult* counted) {
  grpc::ClientContext ctx;
  SetDeadline(ctx, kUnaryDeadline);
  v1::GetSceneRequest req;
  req.set_scene_id(scene_id);
  req.set_revision(revision);
  v1::GetSceneResponse resp;
  CountSent(req, counted);
  const grpc::Status st = scenes_->GetScene(&ctx, req, &resp);
  CountReceived(resp, counted);
  RETURN_IF_ERROR(FromGrpc(
      st, revision.empty() ? absl::StrCat("GetScene '", scene_id, "'")
                           : absl::StrCat("GetScene '", scene_id, "' revision ", revision)));
  SceneRevision scene{resp.revision(), {}};
  for (const v1::EntityDigest& e : resp.entities()) {
    scene.entities[EntityKey(e.ref())] =
        SyncedEntity{static_cast<int>(e.ref().kind()), e.ref().id(), e.digest()};
  }
  return scene;
}

absl::StatusOr<Client::Base> Client::FetchHead(const std::string& scene_id, SyncResult& counted) {
  absl::StatusOr<SceneRevision> head = FetchScene(scene_id, "", &counted);
  if (absl::IsNotFound(head.status())) return Base{};  // a new scene
  return head;
}

absl::Status Client::WriteBlob(const Digest& digest, const std::string& bytes,
                               SyncResult& counted) {
  grpc::ClientContext ctx;
  SetDeadline(ctx, kUploadDeadline);
  v1::WriteBlobResponse resp;
  std::unique_ptr<grpc::ClientWriter<v1::WriteBlobChunk>> writer = blobs_->WriteBlob(&ctx, &resp);
  size_t offset = 0;
  do {
    v1::WriteBlobChunk chunk;
    if (offset == 0) *chunk.mutable_digest() = ToProto(digest);
    const size_t n = std::min(kChunkBytes, bytes.size() - offset);
    chunk.set_offset(static_cast<int64_t>(offset));
    chunk.set_data(bytes.substr(offset, n));
    offset += n;
    chunk.set_finish(offset == bytes.size());
    CountSent(chunk, &counted);
    if (!writer->Write(chunk)) break;  // the server ended the stream: Finish says why
  } while (offset < bytes.size());
  writer->WritesDone();
  const grpc::Status st = writer->Finish();
  CountReceived(resp, &counted);
  return FromGrpc(st, absl::StrCat("WriteBlob ", digest.ToString()));
}

absl::StatusOr<std::pair<int, int64_t>> Client::UploadMissing(const ImportedScene& scene,
                                                              const std::vector<Digest>& blobs,
                                                              SyncResult& counted) {
  if (blobs.empty()) return std::pair<int, int64_t>(0, 0);
  grpc::ClientContext ctx;
  SetDeadline(ctx, kUnaryDeadline);
  v1::FindMissingBlobsRequest req;
  for (const Digest& d : blobs) *req.add_digests() = ToProto(d);
  v1::FindMissingBlobsResponse resp;
  CountSent(req, &counted);
  const grpc::Status st = blobs_->FindMissingBlobs(&ctx, req, &resp);
  CountReceived(resp, &counted);
  RETURN_IF_ERROR(FromGrpc(st, "FindMissingBlobs"));
  std::pair<int, int64_t> sent{0, 0};
  for (const v1::Digest& pd : resp.missing()) {
    const Digest d = FromProto(pd);
    auto it = scene.blobs.find(d.hash);
    if (it == scene.blobs.end() || static_cast<int64_t>(it->second.size()) != d.size) {
      return absl::InternalError(
          absl::StrCat("the server asks for blob ", d.ToString(), ", which this scene lacks"));
    }
    RETURN_IF_ERROR(WriteBlob(d, it->second, counted));
    sent.first += 1;
    sent.second += d.size;
  }
  return sent;
}

absl::StatusOr<SyncResult> Client::Sync(const std::string& scene_id, const ImportedScene& scene,
                                        const std::string& out_dir) {
  const CurrentScene cur = Current(scene);
  SyncResult result;
  Base base;
  absl::StatusOr<SyncState> state = LoadSyncState(out_dir);
  if (!state.ok()) {
    std::fprintf(stderr, "cloudgi: warning: %s; starting from the server's state\n",
                 std::string(state.status().message()).c_str());
  }
  if (state.ok() && state->scene_id == scene_id && state->server == identity_ &&
      !state->revision.empty()) {
    base = Base{state->revision, state->entities};
  } else {
    ASSIGN_OR_RETURN(base, FetchHead(scene_id, result));
    result.rebased = !base.revision.empty();
  }
  // Only the blobs of entities that differ from the base can be new to the server: the base's
  // entities had theirs when it accepted them (and ApplyPatch's FAILED_PRECONDITION below
  // catches a store that lost some).
  std::set<Digest> changed;
  for (const auto& [key, entity] : cur.entities) {
    auto it = base.entities.find(key);
    if (it != base.entities.end() && it->second.digest == cur.digests.at(key).digest) continue;
    for (const Digest& d : BlobsOf(entity)) {
      if (!d.empty()) changed.insert(d);
    }
  }
  ASSIGN_OR_RETURN(
      auto sent, UploadMissing(scene, std::vector<Digest>(changed.begin(), changed.end()), result));
  bool reuploaded = false, refetched = false;
  for (;;) {
    const v1::ScenePatch patch = MakePatch(scene_id, base.revision, cur, base.entities);
    grpc::ClientContext ctx;
    SetDeadline(ctx, kUnaryDeadline);
    v1::ApplyPatchResponse resp;
    CountSent(patch, &result);
    const grpc::Status st = scenes_->ApplyPatch(&ctx, patch, &resp);
    CountReceived(resp, &result);
    const grpc::StatusCode code = st.error_code();
    if (st.ok()) {
      result.revision = resp.revision();
      result.upserts = patch.upserts_size();
      result.removals = patch.removals_size();
      break;
    }
    if ((code == grpc::StatusCode::ABORTED || code == grpc::StatusCode::NOT_FOUND) && !refetched) {
      // Someone else moved the head, or the server never saw our base: re-base on its head.
      refetched = true;
      result.rebased = true;
      ASSIGN_OR_RETURN(base, FetchHead(scene_id, result));
      continue;
    }
    if (code == grpc::StatusCode::FAILED_PRECONDITION && !reuploaded) {
      // Blobs went missing between FindMissingBlobs and ApplyPatch: upload what it lacks now.
      reuploaded = true;
      ASSIGN_OR_RETURN(auto more, UploadMissing(scene, cur.blobs, result));
      sent.first += more.first;
      sent.second += more.second;
      continue;
    }
    return FromGrpc(st, absl::StrCat("ApplyPatch to scene '", scene_id, "'"));
  }
  result.blobs_uploaded = sent.first;
  result.bytes_uploaded = sent.second;
  RETURN_IF_ERROR(
      SaveSyncState(out_dir, SyncState{scene_id, identity_, result.revision, cur.digests}));
  return result;
}

}  // namespace cloudgi
