// Client tests' side of tests/service/service_test_util.h: a real server on 127.0.0.1:0 and a
// small scene, behind a header free of server types (server/store's Manifest and the client's
// share a name, so no file can include both).
#ifndef CLOUDGI_TESTS_CLIENT_TEST_SERVER_H_
#define CLOUDGI_TESTS_CLIENT_TEST_SERVER_H_

#include <grpcpp/grpcpp.h>

#include <filesystem>
#include <memory>
#include <string>

#include "common/gltf_import.h"
#include "server/service/embedded.h"

namespace cloudgi::testing {

class TestServer;

std::shared_ptr<TestServer> StartTestServer(const ServerOptions& options);
int PortOf(const TestServer& server);
std::shared_ptr<grpc::Channel> ChannelOf(const TestServer& server);

std::filesystem::path TempDir(const std::string& prefix);

// Two 2 m quads, "Quad" at the origin and "Quad2" 3 m along +x, under one point light.
ImportedScene TwoQuads();

}  // namespace cloudgi::testing

#endif  // CLOUDGI_TESTS_CLIENT_TEST_SERVER_H_
