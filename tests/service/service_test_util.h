// Helpers for the service integration tests: a real server on 127.0.0.1:0 over a temp store,
// blob upload, a one-quad scene.
#ifndef CLOUDGI_TESTS_SERVICE_SERVICE_TEST_UTIL_H_
#define CLOUDGI_TESTS_SERVICE_SERVICE_TEST_UTIL_H_

#include <grpcpp/grpcpp.h>
#include <grpcpp/impl/codegen/client_unary_call.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <vector>
#include <memory>
#include <random>
#include <string>

#include "absl/strings/str_cat.h"
#include "cloudgi/v1/blob.grpc.pb.h"
#include "cloudgi/v1/scene.grpc.pb.h"
#include "common/mesh_blob.h"
#include "server/service/convert.h"
#include "server/service/services.h"

namespace cloudgi::testing {

inline std::filesystem::path MakeTempDir(absl::string_view prefix) {
  auto dir = std::filesystem::temp_directory_path() /
             absl::StrCat(prefix, "_", ::getpid(), "_", std::random_device()());
  std::filesystem::create_directories(dir);
  return dir;
}

// A CloudGI server listening on 127.0.0.1 with a kernel-chosen port.
class TestServer {
 public:
  static std::unique_ptr<TestServer> Start(const ServerOptions& options) {
    EnableHealthAndReflection();
    auto services = CloudgiServices::Create(options);
    EXPECT_TRUE(services.ok()) << services.status();
    if (!services.ok()) return nullptr;
    auto s = std::unique_ptr<TestServer>(new TestServer());
    s->services_ = *std::move(services);
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &s->port_);
    s->services_->RegisterWith(builder);
    s->server_ = builder.BuildAndStart();
    EXPECT_NE(s->port_, 0);
    s->channel_ = grpc::CreateChannel(absl::StrCat("127.0.0.1:", s->port_),
                                      grpc::InsecureChannelCredentials());
    return s;
  }
  ~TestServer() {
    services_->Shutdown();
    server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
    server_->Wait();
  }
  std::shared_ptr<grpc::Channel> channel() const { return channel_; }
  int port() const { return port_; }

 private:
  TestServer() = default;
  std::unique_ptr<CloudgiServices> services_;
  std::unique_ptr<grpc::Server> server_;
  std::shared_ptr<grpc::Channel> channel_;
  int port_ = 0;
};

// grpc.health.v1.Health/Check with an empty request (service ""), sent as raw bytes because
// Debian's gRPC ships no client code for the health proto; SERVING encodes as field 1 = 1.
inline bool HealthServing(TestServer& server) {
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  grpc::Slice empty("", 0);
  grpc::ByteBuffer req(&empty, 1), resp;
  const grpc::Status st = grpc::internal::BlockingUnaryCall<grpc::ByteBuffer, grpc::ByteBuffer>(
      server.channel().get(),
      grpc::internal::RpcMethod("/grpc.health.v1.Health/Check",
                                grpc::internal::RpcMethod::NORMAL_RPC),
      &ctx, req, &resp);
  if (!st.ok()) return false;
  std::vector<grpc::Slice> slices;
  if (!resp.Dump(&slices).ok()) return false;
  std::string bytes;
  for (const auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  return bytes == std::string("\x08\x01", 2);
}

// Uploads `bytes` under `digest` in chunks of `chunk` bytes.
inline grpc::Status WriteBlob(v1::BlobService::Stub& blobs, const std::string& bytes,
                              const Digest& digest, size_t chunk = 1 << 20) {
  grpc::ClientContext ctx;
  v1::WriteBlobResponse resp;
  auto writer = blobs.WriteBlob(&ctx, &resp);
  size_t off = 0;
  do {
    v1::WriteBlobChunk c;
    if (off == 0) *c.mutable_digest() = ToProto(digest);
    c.set_offset(static_cast<int64_t>(off));
    c.set_data(bytes.substr(off, chunk));
    off += c.data().size();
    c.set_finish(off >= bytes.size());
    if (!writer->Write(c)) break;
  } while (off < bytes.size());
  writer->WritesDone();
  return writer->Finish();
}

inline grpc::Status UploadBlob(v1::BlobService::Stub& blobs, const std::string& bytes) {
  return WriteBlob(blobs, bytes, DigestOf(bytes));
}

// A 2 m x 2 m quad in the y = 0 plane facing +Y, lightmap UV (u, v) = ((x + 1) / 2, (z + 1) / 2).
inline MeshData QuadMesh() {
  MeshData m;
  m.positions = {{-1, 0, -1}, {1, 0, -1}, {1, 0, 1}, {-1, 0, 1}};
  m.normals.assign(4, glm::vec3(0, 1, 0));
  m.uv0 = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  m.uv1 = m.uv0;
  m.indices = {0, 2, 1, 0, 3, 2};
  m.primitives = {{0, 6}};
  return m;
}

// A scene of one quad model "Quad" and one point light "Bulb".
inline Scene QuadScene(const Digest& mesh, glm::vec3 light_pos, float intensity) {
  Scene s;
  Model m;
  m.id = "Quad";
  m.name = "QuadMesh";
  m.mesh = mesh;
  m.material_ids = {""};
  s.models[m.id] = m;
  Light l;
  l.id = "Bulb";
  l.type = LightType::kPoint;
  l.intensity = intensity;
  l.position = light_pos;
  s.lights[l.id] = l;
  return s;
}

inline v1::ScenePatch FullPatch(const std::string& scene_id, const std::string& base,
                                const Scene& scene) {
  v1::ScenePatch p;
  p.set_scene_id(scene_id);
  p.set_base_revision(base);
  for (v1::Entity& e : SceneToEntities(scene)) *p.add_upserts() = std::move(e);
  return p;
}

}  // namespace cloudgi::testing

#endif  // CLOUDGI_TESTS_SERVICE_SERVICE_TEST_UTIL_H_
