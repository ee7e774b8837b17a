// Proto <-> plain struct conversion, in one place for both directions: the client turns its
// imported scene into wire entities, the service and worker turn wire entities back into the
// baker's structs. Wire -> struct validates every field and names the entity and field in its
// INVALID_ARGUMENT errors.
#ifndef CLOUDGI_SERVER_SERVICE_CONVERT_H_
#define CLOUDGI_SERVER_SERVICE_CONVERT_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "cloudgi/v1/bake.pb.h"
#include "cloudgi/v1/types.pb.h"
#include "common/digest.h"
#include "common/scene.h"

namespace cloudgi {

v1::Digest ToProto(const Digest& d);
Digest FromProto(const v1::Digest& d);

v1::Entity ToProto(const Model& m);
v1::Entity ToProto(const Material& m);
v1::Entity ToProto(const Light& l);
v1::Entity ToProto(const Environment& e);
// Every entity of the scene, sorted by (kind, id); the environment is id "environment".
std::vector<v1::Entity> SceneToEntities(const Scene& scene);

// Validates and converts; errors name the entity id and field.
absl::StatusOr<Scene> EntitiesToScene(const std::vector<v1::Entity>& entities);

v1::BakeSettings ToProto(const BakeSettings& s);
// Fills defaults for zero fields and range-checks (INVALID_ARGUMENT naming the field).
absl::StatusOr<BakeSettings> FromProto(const v1::BakeSettings& s);

// Stable identity of an entity: (kind, id), and the SHA-256 of its deterministic serialization.
v1::EntityRef RefOf(const v1::Entity& e);
std::string EntityKey(const v1::EntityRef& ref);  // "model/<id>", "light/<id>", ...
std::string EntityDigest(const v1::Entity& e);
// Every blob an entity references (mesh, textures, custom GLSL).
std::vector<Digest> BlobsOf(const v1::Entity& e);

// Added by the service work:
// Validates one entity on its own (every field; INVALID_ARGUMENT naming entity and field).
// EntitiesToScene additionally checks cross-references (duplicate ids, unknown materials).
absl::Status ValidateEntity(const v1::Entity& e);
// Deterministic protobuf serialization (map order fixed): the bytes EntityDigest hashes and the
// bytes the store keeps for an entity.
std::string DeterministicBytes(const google::protobuf::MessageLite& message);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_SERVICE_CONVERT_H_
