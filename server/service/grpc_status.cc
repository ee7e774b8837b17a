#include "server/service/grpc_status.h"

#include <string>

namespace cloudgi {

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  const auto code = static_cast<grpc::StatusCode>(static_cast<int>(status.code()));
  std::string details;
  if (auto payload = status.GetPayload(kDetailsPayloadUrl)) details = std::string(*payload);
  return grpc::Status(code, std::string(status.message()), details);
}

absl::Status FromGrpcStatus(const grpc::Status& status) {
  if (status.ok()) return absl::OkStatus();
  absl::Status out(static_cast<absl::StatusCode>(static_cast<int>(status.error_code())),
                   status.error_message());
  if (!status.error_details().empty()) {
    out.SetPayload(kDetailsPayloadUrl, absl::Cord(status.error_details()));
  }
  return out;
}

}  // namespace cloudgi
