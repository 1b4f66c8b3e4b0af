#include "core/nearest.h"

#include <gtest/gtest.h>

namespace srf {
namespace {

TEST(Nearest, EditDistanceCountsInsertionsDeletionsSubstitutionsAndSwaps) {
  EXPECT_EQ(EditDistance("", ""), 0u);
  EXPECT_EQ(EditDistance("render", "render"), 0u);
  EXPECT_EQ(EditDistance("rendr", "render"), 1u);       // one deletion
  EXPECT_EQ(EditDistance("--framez", "--frames"), 1u);  // one substitution
  EXPECT_EQ(EditDistance("kitten", "sitting"), 3u);
  EXPECT_EQ(EditDistance("depht", "depth"), 1u);  // a swap of neighbours is one edit
  EXPECT_EQ(EditDistance("ca", "abc"), 3u);       // not two: the swapped pair is not edited again
  EXPECT_EQ(EditDistance("", "abc"), 3u);
}

TEST(Nearest, AnswersTyposAndNotUnrelatedWords) {
  const std::vector<std::string> commands = {"run", "rig", "render", "report"};
  EXPECT_EQ(Nearest("rendr", commands), "render");
  EXPECT_EQ(Nearest("reprot", commands), "report");
  EXPECT_EQ(Nearest("frobnicate", commands), std::nullopt);
  EXPECT_EQ(Nearest("render", commands), std::nullopt);  // itself is no suggestion
  EXPECT_EQ(DidYouMean("--framez", {"--frame", "--frames"}), "; did you mean --frame?");
  EXPECT_EQ(DidYouMean("amplitud_m", {"amplitude_m"}, true), "; did you mean \"amplitude_m\"?");
  EXPECT_EQ(DidYouMean("xyz", {"amplitude_m"}), "");
}

}  // namespace
}  // namespace srf
