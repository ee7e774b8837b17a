#include "server/worker/protocol.h"

#include <gtest/gtest.h>

namespace cloudgi {
namespace {

TEST(WorkerProtocolTest, ProgressRoundTrip) {
  const std::string line = FormatProgressLine(0.25, "direct light", "model 'Floor'\nnext", 3, 16);
  EXPECT_EQ(line, "progress 0.2500 direct_light 3/16 model 'Floor' next\n");
  auto p = ParseProgressLine(line);
  ASSERT_TRUE(p.has_value());
  EXPECT_DOUBLE_EQ(p->fraction, 0.25);
  EXPECT_EQ(p->stage, "direct_light");
  EXPECT_EQ(p->message, "model 'Floor' next");
  EXPECT_EQ(p->tiles_done, 3);
  EXPECT_EQ(p->tiles_total, 16);
  EXPECT_EQ(ParseProgressLine(FormatProgressLine(0.5, "direct", "m"))->tiles_total, 0);
  EXPECT_FALSE(ParseProgressLine("progress 0.5 direct 5/3 m").has_value());
  EXPECT_FALSE(ParseProgressLine("progress 0.5 direct m").has_value());
  EXPECT_EQ(ParseProgressLine(FormatProgressLine(7, "x", ""))->fraction, 1.0);
  EXPECT_FALSE(ParseProgressLine("progress nan x").has_value());
  EXPECT_FALSE(ParseProgressLine("progress 1.5 x").has_value());
  EXPECT_FALSE(ParseProgressLine("Mesa warning: something").has_value());
}

TEST(WorkerProtocolTest, ErrorLineKeepsTheCode) {
  const absl::Status st = absl::InvalidArgumentError("model 'Box': no TEXCOORD_1");
  auto back = ParseErrorLine(FormatErrorLine(st));
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(*back, st);
  EXPECT_EQ(ParseErrorLine("error UNAVAILABLE no Vulkan device")->code(),
            absl::StatusCode::kUnavailable);
  EXPECT_FALSE(ParseErrorLine("error BOGUS x").has_value());
  EXPECT_FALSE(ParseErrorLine("Segmentation fault").has_value());
}

}  // namespace
}  // namespace cloudgi
