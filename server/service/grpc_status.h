// absl::Status <-> grpc::Status at the service edge (design §3 status codes).
#ifndef CLOUDGI_SERVER_SERVICE_GRPC_STATUS_H_
#define CLOUDGI_SERVER_SERVICE_GRPC_STATUS_H_

#include <grpcpp/grpcpp.h>

#include "absl/status/status.h"

namespace cloudgi {

// An absl::Status payload under this type URL travels as the grpc::Status error_details
// (raw serialized message bytes, not a google.rpc.Status): ApplyPatch's FAILED_PRECONDITION
// carries its ApplyPatchResponse (with missing_blobs) this way.
inline constexpr char kDetailsPayloadUrl[] = "type.googleapis.com/cloudgi.v1.details";

// Codes map one to one (absl and gRPC share the canonical code numbers).
grpc::Status ToGrpcStatus(const absl::Status& status);
absl::Status FromGrpcStatus(const grpc::Status& status);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_SERVICE_GRPC_STATUS_H_
