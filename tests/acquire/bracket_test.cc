#include "acquire/bracket.h"

#include <cmath>

#include <gtest/gtest.h>

namespace srf::acquire {
namespace {

// A linear 12-bit camera: z = round(4095 E t), so X(z) = z / 4095 and the well-exposed levels
// [512, 3583] (hat weight >= 0.25) are E t in [0.125, 0.875]: one exposure covers a ratio of 7.
cv::Mat Expose(const std::vector<double>& radiance, double t) {
  cv::Mat m(1, int(radiance.size()), CV_16UC1);
  for (size_t i = 0; i < radiance.size(); ++i)
    m.at<uint16_t>(0, int(i)) =
        uint16_t(std::clamp(std::round(4095 * radiance[i] * t), 0.0, 4095.0));
  return m;
}

struct Outcome {
  int taken = 0;
  Bracket kept;
  int64_t uncovered = 0;
};

Outcome Simulate(const std::vector<double>& radiance, const AdaptiveLimits& lim) {
  const ResponseCurve r = ResponseCurve::Linear(4096, 1, 0, 4095);
  AdaptiveBracket b(r, lim);
  for (double t = b.Next(); t > 0; t = b.Next()) b.Add(Expose(radiance, t), t);
  return {b.taken(), b.Kept(), b.Uncovered()};
}

bool WellExposed(double e, double t) {
  const double z = std::round(4095 * e * t);
  return z >= 512 && z <= 3583;
}

TEST(AdaptiveBracket, CoversAHundredToOneWithTheFewestExposures) {
  std::vector<double> e;
  for (int i = 0; i <= 200; ++i) e.push_back(std::pow(10.0, -2.0 * i / 200));  // 1 .. 0.01
  AdaptiveLimits lim;
  lim.min_s = 1e-3;
  lim.max_s = 100;  // E = 0.01 needs t >= 12.5
  lim.meter_s = 0.3;
  const Outcome run = Simulate(e, lim);
  EXPECT_EQ(run.uncovered, 0);
  for (double v : e) {
    bool ok = false;
    for (double t : run.kept.exposure_s) ok |= WellExposed(v, t);
    EXPECT_TRUE(ok) << v;
  }
  // A ratio of 100 needs three exposures of ratio 7 each (7^2 < 100 <= 7^3); the metering shot
  // may be one of them or be dropped.
  EXPECT_EQ(run.kept.images.size(), 3u);
  EXPECT_LE(run.taken, 4);
  // Every kept exposure covers a sample no other kept exposure covers.
  for (size_t k = 0; k < run.kept.exposure_s.size(); ++k) {
    bool needed = false;
    for (double v : e) {
      bool others = false;
      for (size_t j = 0; j < run.kept.exposure_s.size(); ++j)
        if (j != k) others |= WellExposed(v, run.kept.exposure_s[j]);
      needed |= WellExposed(v, run.kept.exposure_s[k]) && !others;
    }
    EXPECT_TRUE(needed) << "exposure " << run.kept.exposure_s[k];
  }
}

TEST(AdaptiveBracket, AnExposureThatAddsNothingIsNotKept) {
  const std::vector<double> e(50, 1.0);
  AdaptiveLimits lim;
  lim.min_s = 1e-3;
  lim.max_s = 10;
  lim.meter_s = 5;  // everything saturates
  const Outcome run = Simulate(e, lim);
  EXPECT_EQ(run.taken, 2);
  ASSERT_EQ(run.kept.images.size(), 1u);
  EXPECT_TRUE(WellExposed(1.0, run.kept.exposure_s[0]));
}

TEST(AdaptiveBracket, BlackSamplesAreChasedOnlyDownToTheFloor) {
  std::vector<double> e(40, 0.0);  // shadow: no light at all
  e.insert(e.end(), 40, 1.0);
  AdaptiveLimits lim;
  lim.min_s = 1e-3;
  lim.max_s = 10;
  lim.meter_s = 0.5;
  lim.dynamic_range = 10;  // floor 0.1
  const Outcome run = Simulate(e, lim);
  // 0.5 covers the lit samples; one longer exposure (3.5) shows the shadow is below 0.1 and is
  // dropped, as it made no sample well exposed.
  EXPECT_EQ(run.taken, 2);
  ASSERT_EQ(run.kept.images.size(), 1u);
  EXPECT_DOUBLE_EQ(run.kept.exposure_s[0], 0.5);
  EXPECT_EQ(run.uncovered, 0);
}

TEST(AdaptiveBracket, ClippedHighlightsEndAtTheShortestExposure) {
  std::vector<double> e(40, 1e6);  // beyond what the shortest exposure can hold
  e.insert(e.end(), 40, 1.0);
  AdaptiveLimits lim;
  lim.min_s = 1e-3;
  lim.max_s = 10;
  lim.meter_s = 0.5;
  lim.max_exposures = 6;
  const Outcome run = Simulate(e, lim);
  EXPECT_LE(run.taken, 6);
  double shortest = 1e9;
  for (double t : run.kept.exposure_s) shortest = std::min(shortest, t);
  EXPECT_GE(shortest, lim.min_s);
  EXPECT_EQ(run.uncovered, 40);
}

}  // namespace
}  // namespace srf::acquire
