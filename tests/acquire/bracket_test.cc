#include "acquire/bracket.h"

#include <cmath>
#include <limits>
#include <random>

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

// The bracket's rule stated sample by sample (acquire/bracket.h), with the scan for the next
// exposure over every sample after each frame: what AdaptiveBracket computes in one pass.
class LiteralBracket {
 public:
  LiteralBracket(const ResponseCurve& r, const AdaptiveLimits& lim) : r_(r), lim_(lim) {
    const double half = 0.5 * (r.saturation_level - r.black_level);
    const int margin = int(std::ceil(half * lim.well_weight));
    z_lo_ = r.black_level + margin;
    z_hi_ = r.saturation_level - margin;
    next_ = std::clamp(lim.meter_s, lim.min_s, lim.max_s);
  }
  double Next() const { return next_; }
  bool Add(const cv::Mat& frame, double t) {
    const int ch = r_.channels();
    const int64_t n = int64_t(frame.total()) * ch;
    if (covered_.empty()) {
      covered_.assign(n, false);
      estimate_.assign(n, 0.f);
      lower_.assign(n, 0.f);
      upper_.assign(n, std::numeric_limits<float>::infinity());
    }
    auto x = [&](int c, int z) { return std::exp(r_.log_inverse[c][z]); };
    const int z_est = r_.black_level + (z_lo_ - r_.black_level) / 2;
    int64_t newly = 0;
    for (int64_t i = 0; i < n; ++i) {
      const int c = int(i % ch);
      const int v = frame.depth() == CV_8U ? frame.ptr<uint8_t>()[i] : frame.ptr<uint16_t>()[i];
      const int z = std::min(v, r_.levels - 1);
      const float e = float(x(c, z) * (1.0 / t));
      if (z >= z_lo_ && z <= z_hi_) {
        newly += !covered_[i];
        covered_[i] = true;
        estimate_[i] = e;
      } else if (z > z_hi_) {
        lower_[i] = std::max(lower_[i], float(x(c, z_hi_) * (1.0 / t)));
        if (z < r_.saturation_level && estimate_[i] == 0) estimate_[i] = e;
      } else {
        upper_[i] = std::min(upper_[i], float(x(c, z_lo_) * (1.0 / t)));
        if (z > z_est && estimate_[i] == 0) estimate_[i] = e;
      }
    }
    shortest_ = taken_ ? std::min(shortest_, t) : t;
    longest_ = taken_ ? std::max(longest_, t) : t;
    ++taken_;
    next_ = 0;
    if (taken_ >= lim_.max_exposures) return newly > 0;
    float top = 0;
    for (int64_t i = 0; i < n; ++i) top = std::max({top, estimate_[i], lower_[i]});
    const double floor = top / lim_.dynamic_range;
    double shorter = 0, longer = std::numeric_limits<double>::infinity();
    for (int64_t i = 0; i < n; ++i) {
      if (covered_[i]) continue;
      const int c = int(i % ch);
      if (lower_[i] > 0 && std::isinf(upper_[i]))
        shorter = std::max(shorter, x(c, z_lo_) / (estimate_[i] > 0 ? estimate_[i] : lower_[i]));
      else if (lower_[i] == 0) {
        const double e = estimate_[i] > 0 ? estimate_[i] : upper_[i];
        if (e >= floor && e > 0) longer = std::min(longer, x(c, z_hi_) / e);
      }
    }
    if (shorter > 0 && shortest_ > lim_.min_s * 1.05)
      next_ = std::max(lim_.min_s, std::min(shorter, shortest_ / 1.05));
    else if (std::isfinite(longer) && longest_ < lim_.max_s / 1.05)
      next_ = std::min(lim_.max_s, std::max(longer, longest_ * 1.05));
    return newly > 0;
  }

 private:
  const ResponseCurve& r_;
  AdaptiveLimits lim_;
  int z_lo_, z_hi_;
  std::vector<bool> covered_;
  std::vector<float> estimate_, lower_, upper_;
  double shortest_ = 0, longest_ = 0, next_ = 0;
  int taken_ = 0;
};

// A gamma-like response with per-channel gains, a black level and random radiance over six
// decades (some samples dark, some beyond the shortest exposure).
struct RandomScene {
  ResponseCurve response;
  std::vector<double> radiance;  // per sample, channels interleaved
  int channels;
  cv::Mat Expose(double t, int depth) const {
    cv::Mat m(1, int(radiance.size()) / channels, CV_MAKETYPE(depth, channels));
    const double top = response.saturation_level, black = response.black_level;
    for (size_t i = 0; i < radiance.size(); ++i) {
      const double v = black + (top - black) * std::pow(std::min(1.0, radiance[i] * t), 1 / 2.2);
      const int z = int(std::clamp(std::round(v), 0.0, double(response.levels - 1)));
      if (depth == CV_8U)
        m.ptr<uint8_t>()[i] = uint8_t(z);
      else
        m.ptr<uint16_t>()[i] = uint16_t(z);
    }
    return m;
  }
};

RandomScene MakeRandomScene(int levels, int channels, int samples, uint64_t seed) {
  RandomScene s;
  s.channels = channels;
  const int black = levels / 40, sat = levels - 1;
  s.response.levels = levels;
  s.response.black_level = black;
  s.response.saturation_level = sat;
  for (int c = 0; c < channels; ++c) {
    std::vector<double> g(levels);
    for (int z = 0; z < levels; ++z)
      g[z] = 2.2 * std::log(std::max(0.5, double(z - black)) / (sat - black)) + 0.1 * c;
    s.response.log_inverse.push_back(g);
  }
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-2, 4);
  for (int i = 0; i < samples * channels; ++i)
    s.radiance.push_back(i % 17 == 0 ? 0.0 : std::pow(10.0, u(rng)));
  return s;
}

TEST(AdaptiveBracket, DecidesExactlyAsTheRuleStatedSampleBySample) {
  struct Case {
    int levels, channels, depth, pixels;
  };
  // The last case is large enough for the pass to be cut into chunks run side by side.
  for (const Case k :
       {Case{4096, 3, CV_16U, 3000}, Case{256, 3, CV_8U, 3000}, Case{4096, 1, CV_16U, 3000},
        Case{256, 1, CV_8U, 3000}, Case{4096, 3, CV_16U, 200000}}) {
    for (uint64_t seed : {1, 2, 3}) {
      const RandomScene s = MakeRandomScene(k.levels, k.channels, k.pixels, seed);
      AdaptiveLimits lim;
      lim.min_s = 1e-5;
      lim.max_s = 10;
      lim.meter_s = 1e-2;
      lim.dynamic_range = seed == 3 ? 1e7 : 500;
      lim.max_exposures = 8;
      AdaptiveBracket ours(s.response, lim);
      LiteralBracket literal(s.response, lim);
      int steps = 0;
      while (ours.Next() > 0 || literal.Next() > 0) {
        ASSERT_EQ(ours.Next(), literal.Next()) << "levels " << k.levels << " seed " << seed;
        const double t = ours.Next();
        const cv::Mat f = s.Expose(t, k.depth);
        EXPECT_EQ(ours.Add(f, t), literal.Add(f, t)) << "exposure " << t;
        ++steps;
      }
      EXPECT_GE(steps, 3) << "a bracket of several exposures";
    }
  }
}

}  // namespace
}  // namespace srf::acquire
