// LightmapCollector (client/client.h) on hand-made events: an unchanged notice without a digest
// stands for the digest the client stated for that model, and one for a model the client holds
// nothing of is refused, naming the model.
#include <gtest/gtest.h>

#include <string>

#include "client/client.h"
#include "cloudgi/v1/bake.pb.h"

namespace cloudgi {
namespace {

v1::BakeEvent Unchanged(const std::string& id) {
  v1::BakeEvent ev;
  ev.mutable_lightmap()->set_model_id(id);
  ev.mutable_lightmap()->set_unchanged(true);
  ev.mutable_lightmap()->set_reused(true);
  return ev;
}

TEST(LightmapCollectorTest, AnUnchangedNoticeWithoutADigestIsTheOneWeHold) {
  const std::string held(64, 'a');
  LightmapCollector collector({"held", "other"}, {{"held", held}}, /*known_revision=*/true);
  ASSERT_TRUE(collector.OnEvent(Unchanged("held"), nullptr).ok());
  const absl::Status refused = collector.OnEvent(Unchanged("other"), nullptr);
  EXPECT_EQ(refused.code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(refused.message().find("'other'"), std::string::npos) << refused.message();
  auto received = collector.TakeReceived();
  ASSERT_EQ(received.count("held"), 1u);
  EXPECT_EQ(received.at("held").ready.digest().hash(), held);
  EXPECT_TRUE(received.at("held").ready.reused());
  EXPECT_FALSE(received.at("held").lightmap.has_value());
}

}  // namespace
}  // namespace cloudgi
