#include "client/cli.h"

#include <gtest/gtest.h>

namespace cloudgi {
namespace {

TEST(ParseBakeArgsTest, Defaults) {
  absl::StatusOr<BakeCommand> c = ParseBakeArgs({"scenes/room.glb", "-o", "out"}, "/s");
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->scene_path, "scenes/room.glb");
  EXPECT_EQ(c->out_dir, "out");
  EXPECT_EQ(c->scene_id, "room");
  EXPECT_EQ(c->store, "/s");
  EXPECT_TRUE(c->server.empty());
  EXPECT_EQ(c->settings.texel_density, BakeSettings::kDefaultTexelDensity);
  EXPECT_EQ(c->settings.resolution, 0);
}

TEST(ParseBakeArgsTest, AllFlagsBothSpellings) {
  absl::StatusOr<BakeCommand> c = ParseBakeArgs(
      {"--server=127.0.0.1:5000", "a.gltf", "--output", "o", "--scene-id", "x", "--texel-density",
       "8.5", "--resolution=32", "--min-size", "8", "--max-size", "64", "--store", "st"},
      "");
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->server, "127.0.0.1:5000");
  EXPECT_EQ(c->scene_id, "x");
  EXPECT_FLOAT_EQ(c->settings.texel_density, 8.5f);
  EXPECT_EQ(c->settings.resolution, 32);
  EXPECT_EQ(c->settings.min_size, 8);
  EXPECT_EQ(c->settings.max_size, 64);
  EXPECT_EQ(c->store, "st");
  absl::StatusOr<BakeCommand> indirect = ParseBakeArgs(
      {"a.gltf", "-o", "o", "--bounces", "3", "--indirect-scale=0.5", "--supersample", "4"}, "/s");
  ASSERT_TRUE(indirect.ok()) << indirect.status();
  EXPECT_EQ(indirect->settings.supersample, 4);
  EXPECT_EQ(indirect->settings.bounces, 3);
  EXPECT_FLOAT_EQ(indirect->settings.indirect_resolution_scale, 0.5f);
  absl::StatusOr<BakeCommand> tiled =
      ParseBakeArgs({"a.gltf", "-o", "o", "--tile-size", "64", "--margin=16"}, "/s");
  ASSERT_TRUE(tiled.ok()) << tiled.status();
  EXPECT_FLOAT_EQ(tiled->settings.tile_size, 64.0f);
  EXPECT_FLOAT_EQ(tiled->settings.tile_margin, 16.0f);
  EXPECT_EQ(ParseBakeArgs({"a.gltf", "-o", "o", "--margin", "-2"}, "/s").status().code(),
            absl::StatusCode::kInvalidArgument);
  // --memory-budget: K/M/G/T suffixes, a bare number is MiB, 64 MiB at least.
  const auto budget = [](const std::string& v) {
    absl::StatusOr<BakeCommand> cmd =
        ParseBakeArgs({"a.gltf", "-o", "o", "--memory-budget", v}, "/s");
    return cmd.ok() ? cmd->settings.memory_budget_bytes : int64_t{-1};
  };
  EXPECT_EQ(budget("8G"), int64_t{8} << 30);
  EXPECT_EQ(budget("512m"), int64_t{512} << 20);
  EXPECT_EQ(budget("1.5G"), int64_t{3} << 29);
  EXPECT_EQ(budget("2048"), int64_t{2} << 30);
  EXPECT_EQ(budget("32M"), -1);
  EXPECT_EQ(budget("lots"), -1);
  EXPECT_EQ(budget("8X"), -1);
  EXPECT_EQ(ParseBakeArgs({"a.gltf", "-o", "o"}, "/s")->settings.memory_budget_bytes, 0);
}

TEST(ParseBakeArgsTest, UsageErrorsNameTheProblem) {
  const auto message = [](std::vector<std::string> args) {
    absl::StatusOr<BakeCommand> c = ParseBakeArgs(args, "/s");
    EXPECT_FALSE(c.ok());
    EXPECT_EQ(c.status().code(), absl::StatusCode::kInvalidArgument);
    return std::string(c.status().message());
  };
  EXPECT_NE(message({"-o", "out"}).find("scene file"), std::string::npos);
  EXPECT_NE(message({"a.gltf"}).find("-o"), std::string::npos);
  EXPECT_NE(message({"a.gltf", "-o", "o", "--resolution", "abc"}).find("--resolution"),
            std::string::npos);
  EXPECT_NE(message({"a.gltf", "-o", "o", "--resolution", "0"}).find("--resolution"),
            std::string::npos);
  EXPECT_NE(message({"a.gltf", "-o", "o", "--texel-density", "-1"}).find("--texel-density"),
            std::string::npos);
  EXPECT_NE(
      message({"a.gltf", "-o", "o", "--min-size", "64", "--max-size", "32"}).find("--min-size"),
      std::string::npos);
  EXPECT_NE(message({"a.gltf", "-o", "o", "--frobnicate", "1"}).find("--frobnicate"),
            std::string::npos);
  EXPECT_NE(message({"a.gltf", "-o", "o", "--bounces", "17"}).find("--bounces"), std::string::npos);
  EXPECT_NE(message({"a.gltf", "-o", "o", "--supersample", "9"}).find("--supersample"),
            std::string::npos);
  EXPECT_NE(message({"a.gltf", "-o", "o", "--indirect-scale", "2"}).find("--indirect-scale"),
            std::string::npos);
  EXPECT_NE(message({"a.gltf", "-o"}).find("missing value"), std::string::npos);
  EXPECT_NE(message({"a.gltf", "b.gltf", "-o", "o"}).find("b.gltf"), std::string::npos);
  EXPECT_NE(message({"a.gltf", "-o", "o", "--server", "nocolon"}).find("HOST:PORT"),
            std::string::npos);
}

TEST(ParseBakeArgsTest, Help) {
  absl::StatusOr<BakeCommand> c = ParseBakeArgs({"a.gltf", "--help"}, "");
  ASSERT_TRUE(c.ok());
  EXPECT_TRUE(c->help);
  EXPECT_NE(BakeUsage().find("--texel-density"), std::string::npos);
  EXPECT_NE(MainUsage().find("bake"), std::string::npos);
}

}  // namespace
}  // namespace cloudgi
