#include "bench/pareto.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

namespace srf::bench {
namespace {

TEST(Pareto, FrontHoldsExactlyTheUndominatedPoints) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.01, 10);
  std::vector<TradeOffPoint> p;
  for (int i = 0; i < 300; ++i) p.push_back({std::to_string(i), u(rng), u(rng), ""});
  p.push_back({"nan", NAN, 0.001, ""});
  const std::vector<int> front = ParetoFront(p);
  ASSERT_FALSE(front.empty());
  std::vector<bool> on(p.size(), false);
  for (int i : front) on[i] = true;
  for (int i = 0; i < int(p.size()); ++i) {
    bool dominated = !std::isfinite(p[i].seconds);
    for (int j = 0; j < int(p.size()) && !dominated; ++j)
      dominated = j != i && std::isfinite(p[j].seconds) && p[j].seconds <= p[i].seconds &&
                  p[j].error <= p[i].error &&
                  (p[j].seconds < p[i].seconds || p[j].error < p[i].error);
    EXPECT_EQ(on[i], !dominated) << i;
  }
  for (size_t k = 1; k < front.size(); ++k) {
    EXPECT_GT(p[front[k]].seconds, p[front[k - 1]].seconds);
    EXPECT_LT(p[front[k]].error, p[front[k - 1]].error);
  }
}

TEST(Pareto, PresetsAreTheEndsAndTheKneeOfTheFront) {
  // error = 1/time beyond a knee at time 1: points on an L-shaped front.
  std::vector<TradeOffPoint> p = {{"a", 0.1, 10, ""}, {"b", 0.3, 2, ""},   {"knee", 1, 0.2, ""},
                                  {"c", 3, 0.15, ""}, {"d", 10, 0.12, ""}, {"worse", 5, 5, ""}};
  const std::vector<int> front = ParetoFront(p);
  ASSERT_EQ(front.size(), 5u);
  const std::vector<int> presets = ChoosePresets(p, front);
  ASSERT_EQ(presets.size(), 3u);
  EXPECT_EQ(p[presets[0]].label, "a");
  EXPECT_EQ(p[presets[1]].label, "knee");
  EXPECT_EQ(p[presets[2]].label, "d");
  for (int i : presets) p[i].preset = p[i].label;
  const cv::Mat plot = PlotTradeOff(p, front, "test", "error");
  EXPECT_EQ(plot.type(), CV_8UC3);
  EXPECT_GT(cv::countNonZero(plot.reshape(1) != 255), 1000);
}

}  // namespace
}  // namespace srf::bench
