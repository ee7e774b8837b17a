#include "client/cli.h"

#include <gtest/gtest.h>

#include "absl/strings/str_cat.h"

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

TEST(ParseBakeArgsTest, IncrementalFlags) {
  absl::StatusOr<BakeCommand> c =
      ParseBakeArgs({"a.gltf", "--exact", "-o", "o", "--tag", "v1.2_rc-3"}, "/s");
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_TRUE(c->settings.exact);
  EXPECT_EQ(c->out_dir, "o") << "--exact takes no value";
  EXPECT_EQ(c->tag, "v1.2_rc-3");
  c = ParseBakeArgs({"a.gltf", "-o", "o", "--reuse-threshold=0.02"}, "/s");
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_FALSE(c->settings.exact);
  EXPECT_FLOAT_EQ(c->settings.reuse_threshold, 0.02f);
  EXPECT_FLOAT_EQ(ParseBakeArgs({"a.gltf", "-o", "o"}, "/s")->settings.reuse_threshold,
                  BakeSettings::kDefaultReuseThreshold);
  EXPECT_TRUE(ParseBakeArgs({"a.gltf", "-o", "o"}, "/s")->tag.empty());

  const auto message = [](std::vector<std::string> args) {
    args.insert(args.begin(), {"a.gltf", "-o", "o"});
    absl::StatusOr<BakeCommand> cmd = ParseBakeArgs(args, "/s");
    EXPECT_EQ(cmd.status().code(), absl::StatusCode::kInvalidArgument);
    return std::string(cmd.status().message());
  };
  // 0 would travel as "the default"; no reuse is --exact.
  for (const char* bad : {"0", "-0.1", "1.5", "nan", "x", ""}) {
    const std::string m = message({"--reuse-threshold", bad});
    EXPECT_NE(m.find("--reuse-threshold"), std::string::npos) << bad << ": " << m;
    EXPECT_NE(m.find(absl::StrCat("'", bad, "'")), std::string::npos) << m;
  }
  EXPECT_NE(message({"--reuse-threshold", "0"}).find("--exact"), std::string::npos);
  EXPECT_NE(message({"--exact=yes"}).find("--exact: takes no value"), std::string::npos);
  for (const std::string& bad : {std::string("a/b"), std::string("v 1"), std::string(""),
                                 std::string("HEAD"), std::string(64, 'a')}) {
    const std::string m = message({"--tag", bad});
    EXPECT_NE(m.find("--tag"), std::string::npos) << m;
    EXPECT_NE(m.find(absl::StrCat("'", bad, "'")), std::string::npos) << m;
  }
  EXPECT_TRUE(ParseBakeArgs({"a.gltf", "-o", "o", "--tag", std::string(63, 'a')}, "/s").ok());
}

TEST(ParseMinpatchArgsTest, RevisionsTagsAndSettings) {
  const std::string rev(64, 'c');
  absl::StatusOr<MinpatchCommand> c =
      ParseMinpatchArgs({"--from", "v1", "--to=HEAD", "-o", "patch", "--state", "out",
                         "--detailed-exitcode", "--resolution", "32", "--exact"},
                        "/s");
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->from, "v1");
  EXPECT_EQ(c->to, "HEAD");
  EXPECT_EQ(c->patch_dir, "patch");
  EXPECT_EQ(c->state_dir, "out");
  EXPECT_TRUE(c->detailed_exitcode);
  EXPECT_EQ(c->settings.resolution, 32);
  EXPECT_TRUE(c->settings.exact);
  EXPECT_EQ(c->settings.bounces, BakeSettings::kDefaultCliBounces) << "the same default as bake";
  EXPECT_EQ(c->store, "/s");
  EXPECT_TRUE(c->scene_id.empty()) << "taken from the state at run time";
  // Revisions need neither --state nor tags; upper case is accepted and lowered.
  c = ParseMinpatchArgs({"--from", std::string(64, 'A'), "--to", rev, "-o", "p", "--scene-id",
                         "room", "--server", "127.0.0.1:1"},
                        "");
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->from, std::string(64, 'a'));
  EXPECT_FALSE(c->detailed_exitcode);

  const auto message = [](std::vector<std::string> args) {
    absl::StatusOr<MinpatchCommand> cmd = ParseMinpatchArgs(args, "/s");
    EXPECT_EQ(cmd.status().code(), absl::StatusCode::kInvalidArgument);
    return std::string(cmd.status().message());
  };
  EXPECT_NE(message({"--to", rev, "-o", "p", "--scene-id", "s"}).find("missing --from"),
            std::string::npos);
  EXPECT_NE(message({"--from", rev, "--to", rev, "--scene-id", "s"}).find("-o"), std::string::npos);
  EXPECT_NE(message({"--from", rev, "--to", rev, "-o", "p"}).find("--scene-id"), std::string::npos);
  const std::string tag_without_state =
      message({"--from", "v1", "--to", rev, "-o", "p", "--scene-id", "s"});
  EXPECT_NE(tag_without_state.find("'v1'"), std::string::npos) << tag_without_state;
  EXPECT_NE(tag_without_state.find("--state"), std::string::npos) << tag_without_state;
  EXPECT_NE(message({"--from", "a/b", "--to", rev, "-o", "p", "--state", "o"}).find("'a/b'"),
            std::string::npos);
  EXPECT_NE(message({"--from", rev, "--to", rev, "-o", "p", "--state", "o", "x"}).find("'x'"),
            std::string::npos);
  EXPECT_NE(
      message({"--from", rev, "--to", rev, "-o", "p", "--state", "o", "--tag", "t"}).find("--tag"),
      std::string::npos);
  EXPECT_NE(
      message({"--from", rev, "--to", rev, "-o", "p", "--state", "o", "--reuse-threshold", "2"})
          .find("--reuse-threshold"),
      std::string::npos);
}

TEST(ParseBakeArgsTest, Help) {
  absl::StatusOr<BakeCommand> c = ParseBakeArgs({"a.gltf", "--help"}, "");
  ASSERT_TRUE(c.ok());
  EXPECT_TRUE(c->help);
  EXPECT_NE(BakeUsage().find("--texel-density"), std::string::npos);
  EXPECT_NE(MainUsage().find("bake"), std::string::npos);
  EXPECT_NE(MainUsage().find("minpatch"), std::string::npos);
  EXPECT_NE(MainUsage().find("--detailed-exitcode"), std::string::npos);
  EXPECT_NE(BakeUsage().find("--exact"), std::string::npos);
  EXPECT_NE(BakeUsage().find("--reuse-threshold"), std::string::npos);
  EXPECT_NE(BakeUsage().find("--tag"), std::string::npos);
  EXPECT_NE(MinpatchUsage().find("--state"), std::string::npos);
  EXPECT_NE(MinpatchUsage().find("--texel-density"), std::string::npos);
  absl::StatusOr<MinpatchCommand> m = ParseMinpatchArgs({"--help"}, "");
  ASSERT_TRUE(m.ok());
  EXPECT_TRUE(m->help);
}

}  // namespace
}  // namespace cloudgi
