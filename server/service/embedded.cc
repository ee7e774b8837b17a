#include "server/service/embedded.h"

#include <chrono>

#include "common/status_macros.h"
#include "server/service/services.h"

namespace cloudgi {
namespace {

class EmbeddedServerImpl final : public EmbeddedServer {
 public:
  EmbeddedServerImpl(std::unique_ptr<CloudgiServices> services,
                     std::unique_ptr<grpc::Server> server)
      : services_(std::move(services)), server_(std::move(server)) {}

  ~EmbeddedServerImpl() override {
    services_->Shutdown();  // ends running bakes, so their streams can finish
    server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(1));
    server_->Wait();
  }

  std::shared_ptr<grpc::Channel> Channel() override {
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(kMaxReceiveMessageBytes);
    return server_->InProcessChannel(args);
  }

 private:
  std::unique_ptr<CloudgiServices> services_;
  std::unique_ptr<grpc::Server> server_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<EmbeddedServer>> EmbeddedServer::Start(
    const ServerOptions& options) {
  EnableHealthAndReflection();
  ASSIGN_OR_RETURN(std::unique_ptr<CloudgiServices> services, CloudgiServices::Create(options));
  grpc::ServerBuilder builder;
  services->RegisterWith(builder);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server) return absl::InternalError("embedded gRPC server failed to start");
  return std::unique_ptr<EmbeddedServer>(
      new EmbeddedServerImpl(std::move(services), std::move(server)));
}

}  // namespace cloudgi
