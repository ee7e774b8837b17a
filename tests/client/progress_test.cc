#include "client/progress.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>

namespace cloudgi {
namespace {

TEST(ProgressFormatTest, PlainLines) {
  EXPECT_EQ(FormatProgressLine({0.42, "direct", "Floor"}), "[ 42%] direct: Floor");
  EXPECT_EQ(FormatProgressLine({0.0, "queued", ""}), "[  0%] queued");
  EXPECT_EQ(FormatProgressLine({1.0, "done", ""}), "[100%] done");
}

TEST(ProgressFormatTest, PercentRoundsDownAndClamps) {
  EXPECT_EQ(FormatProgressLine({0.999, "encode", ""}), "[ 99%] encode");
  EXPECT_EQ(FormatProgressLine({1.7, "encode", ""}), "[100%] encode");
  EXPECT_EQ(FormatProgressLine({-3, "x", ""}), "[  0%] x");
  EXPECT_EQ(FormatProgressLine({0.29, "x", ""}), "[ 29%] x");  // 0.29*100 = 28.999...
}

TEST(ProgressFormatTest, BarFitsTheTerminal) {
  const std::string bar = FormatProgressBar({0.5, "direct", "Floor", 12}, 80);
  EXPECT_EQ(bar, "[##########----------]  50% direct: Floor  ETA 12s");
  EXPECT_EQ(FormatProgressBar({0.5, "direct", "Floor", 12, 3, 16}, 80),
            "[##########----------]  50% direct: Floor  tiles 3/16  ETA 12s");
  const std::string cut = FormatProgressBar({0.5, "direct", std::string(200, 'x')}, 40);
  EXPECT_EQ(cut.size(), 39u);
}

std::string Captured(std::FILE* f) {
  std::fflush(f);
  std::rewind(f);
  std::string s;
  for (int c; (c = std::fgetc(f)) != EOF;) s += static_cast<char>(c);
  return s;
}

TEST(ProgressPrinterTest, NonTtyPrintsOneLinePerChangeWithoutCarriageReturns) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  ProgressPrinter p(f, /*tty=*/false);
  p.Update({0.1, "gbuffer", "Floor"});
  p.Update({0.1, "gbuffer", "Floor"});  // repeat: skipped
  p.Update({0.5, "direct", "Floor"});
  p.Finish();
  EXPECT_EQ(Captured(f), "[ 10%] gbuffer: Floor\n[ 50%] direct: Floor\n");
  std::fclose(f);
}

TEST(ProgressPrinterTest, TtyRedrawsOneLine) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  ProgressPrinter p(f, /*tty=*/true);
  p.Update({0.1, "gbuffer", "LongModelName"});
  p.Update({0.5, "direct", "A"});
  p.Finish();
  const std::string out = Captured(f);
  EXPECT_EQ(out.find('\n'), out.size() - 1);  // one newline, at the end
  EXPECT_EQ(out.front(), '\r');
  EXPECT_NE(out.find("\r[##########----------]  50% direct: A"), std::string::npos);
  std::fclose(f);
}

}  // namespace
}  // namespace cloudgi
