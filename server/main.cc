// cloudgi-server: the CloudGI daemon (design §1). gRPC front door over a local store; bakes run
// in cloudgi-worker children. Prints "cloudgi-server: listening on HOST:PORT" once serving
// (with the real port when --listen asks for port 0), then runs until SIGINT/SIGTERM.
#include <grpcpp/grpcpp.h>
#include <signal.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "server/service/services.h"

namespace {

constexpr char kUsage[] =
    "usage: cloudgi-server [--listen HOST:PORT] --store DIR [--worker PATH] [--max-bakes N]\n"
    "       [--derived-cache-mb N] [--stream-meshes-above-mb N]\n"
    "  --listen HOST:PORT  address to serve on (default 127.0.0.1:50051; port 0 = any free)\n"
    "  --store DIR         store directory (blobs, scenes, jobs); created if missing\n"
    "  --worker PATH       cloudgi-worker binary (default: $CLOUDGI_WORKER or beside this one)\n"
    "  --max-bakes N       bakes run at the same time (default 1)\n"
    "  --derived-cache-mb N  shadow maps kept for later bakes in DIR/derived (default 2048;\n"
    "                      0 = none)\n"
    "  --stream-meshes-above-mb N  a bake whose meshes are more than this reads them from the\n"
    "                      store as it needs them (default 256; 0 = always)\n";

struct Flags {
  std::string listen = "127.0.0.1:50051";
  cloudgi::ServerOptions options;
};

// Returns an error message, or "" when the flags are fine.
std::string ParseFlags(int argc, char** argv, Flags* f) {
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--help" || flag == "-h") return "help";
    if (i + 1 >= argc) return absl::StrCat(flag, " needs a value");
    const std::string value = argv[++i];
    if (flag == "--listen") {
      f->listen = value;
    } else if (flag == "--store") {
      f->options.store_dir = value;
    } else if (flag == "--worker") {
      f->options.worker_path = value;
    } else if (flag == "--max-bakes") {
      if (!absl::SimpleAtoi(value, &f->options.max_concurrent_bakes) ||
          f->options.max_concurrent_bakes < 1) {
        return absl::StrCat("--max-bakes: expected a positive integer, got '", value, "'");
      }
    } else if (flag == "--derived-cache-mb" || flag == "--stream-meshes-above-mb") {
      int64_t mb = 0;
      if (!absl::SimpleAtoi(value, &mb) || mb < 0 || mb > (int64_t{1} << 40)) {
        return absl::StrCat(flag, ": expected a number of MiB, got '", value, "'");
      }
      (flag == "--derived-cache-mb" ? f->options.derived_cache_bytes
                                    : f->options.stream_meshes_above_bytes) = mb << 20;
    } else {
      return absl::StrCat("unknown flag '", flag, "'");
    }
  }
  if (f->options.store_dir.empty()) return "--store is required";
  return "";
}

std::string HostOf(const std::string& listen) {
  const size_t colon = listen.rfind(':');
  return colon == std::string::npos ? listen : listen.substr(0, colon);
}

}  // namespace

int main(int argc, char** argv) {
  Flags flags;
  if (std::string err = ParseFlags(argc, argv, &flags); !err.empty()) {
    if (err == "help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    std::fprintf(stderr, "cloudgi-server: %s\n%s", err.c_str(), kUsage);
    return 2;
  }
  // Block the shutdown signals in every thread (gRPC's included); main waits for them below.
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGINT);
  sigaddset(&sigs, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);
  signal(SIGPIPE, SIG_IGN);

  cloudgi::EnableHealthAndReflection();
  auto services = cloudgi::CloudgiServices::Create(flags.options);
  if (!services.ok()) {
    std::fprintf(stderr, "cloudgi-server: %s\n", std::string(services.status().message()).c_str());
    return 1;
  }
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort(flags.listen, grpc::InsecureServerCredentials(), &port);
  (*services)->RegisterWith(builder);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server || port == 0) {
    std::fprintf(stderr, "cloudgi-server: cannot listen on %s\n", flags.listen.c_str());
    return 1;
  }
  std::printf("cloudgi-server: listening on %s:%d\n", HostOf(flags.listen).c_str(), port);
  std::fflush(stdout);

  int sig = 0;
  sigwait(&sigs, &sig);
  std::fprintf(stderr, "cloudgi-server: %s, shutting down\n", strsignal(sig));
  (*services)->Shutdown();
  server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(1));
  server->Wait();
  return 0;
}
