#include "core/progress.h"

#include <cstdio>
#include <string>
#include <thread>

#include <gtest/gtest.h>

namespace srf {
namespace {

std::string Capture(bool terminal, int64_t total, int steps, double interval) {
  char* buf = nullptr;
  size_t len = 0;
  FILE* f = open_memstream(&buf, &len);
  Progress::SetOutputForTesting(f, terminal);
  {
    Progress p("merge", total, interval);
    for (int i = 0; i < steps; ++i) {
      p.Advance();
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }
  Progress::SetOutputForTesting(nullptr, false);
  std::fclose(f);
  std::string s(buf, len);
  std::free(buf);
  return s;
}

TEST(Progress, PlainLinesWhenNotATerminal) {
  const std::string s = Capture(false, 50, 50, 0.02);
  EXPECT_NE(s.find("srf: merge: 50/50"), std::string::npos) << s;
  EXPECT_NE(s.find("(done)"), std::string::npos);
  EXPECT_EQ(s.find('\r'), std::string::npos);
  EXPECT_GE(std::count(s.begin(), s.end(), '\n'), 2);  // periodic lines plus the last
}

TEST(Progress, BarWithRateAndTimeLeftOnATerminal) {
  const std::string s = Capture(true, 100, 60, 5.0);
  EXPECT_NE(s.find("\rmerge ["), std::string::npos) << s;
  EXPECT_NE(s.find("left"), std::string::npos) << s;
  EXPECT_NE(s.find("/s"), std::string::npos);
  EXPECT_NE(s.find("60/100"), std::string::npos);
}

}  // namespace
}  // namespace srf
