#include "tests/client/test_server.h"

#include <glm/gtc/matrix_transform.hpp>

#include "tests/service/service_test_util.h"

namespace cloudgi::testing {

std::shared_ptr<TestServer> StartTestServer(const ServerOptions& options) {
  return TestServer::Start(options);
}
int PortOf(const TestServer& server) { return server.port(); }
std::shared_ptr<grpc::Channel> ChannelOf(const TestServer& server) { return server.channel(); }

std::filesystem::path TempDir(const std::string& prefix) { return MakeTempDir(prefix); }

ImportedScene TwoQuads() {
  ImportedScene s;
  const std::string mesh = EncodeMesh(QuadMesh());
  s.scene = QuadScene(DigestOf(mesh), glm::vec3(0.3f, 1.0f, -0.2f), 10.0f);
  Model second = s.scene.models.at("Quad");
  second.id = "Quad2";
  second.world = glm::translate(glm::mat4(1.0f), glm::vec3(3, 0, 0));
  s.scene.models[second.id] = second;
  s.blobs[DigestOf(mesh).hash] = mesh;
  return s;
}

}  // namespace cloudgi::testing
