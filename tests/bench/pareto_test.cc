#include "bench/pareto.h"

#include <algorithm>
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

// With a temporal error the front is three-dimensional; the error front (time ignored) lies on it
// whatever the times, so presets chosen there survive timing noise.
TEST(Pareto, ErrorFrontStaysOnTheFrontUnderTimingNoise) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.01, 10), jitter(0.9, 1.1);
  std::vector<TradeOffPoint> p;
  for (int i = 0; i < 200; ++i) p.push_back({std::to_string(i), u(rng), u(rng), "", u(rng)});
  const std::vector<int> front = ParetoFront(p);
  std::vector<bool> on(p.size(), false);
  for (int i : front) on[i] = true;
  for (int i = 0; i < int(p.size()); ++i) {
    bool dominated = false;
    for (int j = 0; j < int(p.size()) && !dominated; ++j)
      dominated = j != i && p[j].seconds <= p[i].seconds && p[j].error <= p[i].error &&
                  p[j].temporal_error <= p[i].temporal_error &&
                  (p[j].seconds < p[i].seconds || p[j].error < p[i].error ||
                   p[j].temporal_error < p[i].temporal_error);
    EXPECT_EQ(on[i], !dominated) << i;
  }
  const std::vector<int> errors = ErrorFront(p);
  ASSERT_GE(errors.size(), 2u);
  EXPECT_LT(errors.size(), front.size());
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<TradeOffPoint> q = p;
    for (TradeOffPoint& x : q) x.seconds *= jitter(rng);
    const std::vector<int> f = ParetoFront(q);
    for (int i : errors) EXPECT_NE(std::find(f.begin(), f.end(), i), f.end()) << i;
  }
  const std::vector<int> presets = ChoosePresets(p, errors);
  ASSERT_GE(presets.size(), 2u);
  int least = errors[0];
  for (int i : errors)
    if (p[i].Combined() < p[least].Combined()) least = i;
  EXPECT_EQ(presets.front(), errors.front());
  EXPECT_EQ(presets.back(), least);
  const cv::Mat plot = PlotTradeOff(p, front, "test", "temporal error", true);
  EXPECT_GT(cv::countNonZero(plot.reshape(1) != 255), 1000);
}

// Times closer than the noise do not decide: equal errors within it both stay, a point a little
// slower but more accurate takes the place of a faster one, a much faster one still wins.
TEST(Pareto, TimesWithinTheNoiseDoNotDecide) {
  const std::vector<TradeOffPoint> p = {{"a", 1.00, 0.5, "", 0.5},
                                        {"a-tie", 1.04, 0.5, "", 0.5},
                                        {"b-slower-better", 1.04, 0.4, "", 0.5},
                                        {"c-fast", 0.5, 0.9, "", 0.9}};
  auto names = [&](const std::vector<int>& f) {
    std::vector<std::string> n;
    for (int i : f) n.push_back(p[i].label);
    return n;
  };
  EXPECT_EQ(names(ParetoFront(p)), (std::vector<std::string>{"c-fast", "a", "b-slower-better"}));
  EXPECT_EQ(names(ParetoFront(p, 0.05)), (std::vector<std::string>{"c-fast", "b-slower-better"}));
  // Equal in both errors (the same images): one outcome, both stay whatever the times; with one
  // error measured the faster wins beyond the noise.
  const std::vector<TradeOffPoint> ties = {{"a", 1.00, 0.5, "", 0.5}, {"a-tie", 3.0, 0.5, "", 0.5}};
  EXPECT_EQ(ParetoFront(ties, 0.05).size(), 2u);
  const std::vector<TradeOffPoint> flat = {{"a", 1.00, 0.5, ""}, {"a-tie", 1.04, 0.5, ""}};
  EXPECT_EQ(ParetoFront(flat, 0.05).size(), 2u);
  EXPECT_EQ(ParetoFront(flat, 0.01).size(), 1u);
}

}  // namespace
}  // namespace srf::bench
