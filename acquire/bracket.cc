#include "acquire/bracket.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/check.h"
#include "core/error.h"

namespace srf::acquire {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

inline int SampleAt(const cv::Mat& m, int64_t i) {
  return m.depth() == CV_8U ? m.ptr<uint8_t>()[i] : m.ptr<uint16_t>()[i];
}

}  // namespace

AdaptiveBracket::AdaptiveBracket(const ResponseCurve& response, const AdaptiveLimits& limits)
    : response_(response), limits_(limits) {
  CHECK(response.levels > 0 && response.channels() > 0);
  CHECK(limits.min_s > 0 && limits.max_s >= limits.min_s && limits.max_exposures >= 1);
  const int black = response.black_level, sat = response.saturation_level;
  // The hat weight min(z - black, sat - z) / half reaches well_weight at half * well_weight from
  // either end.
  const double half = 0.5 * (sat - black);
  const int margin = int(std::ceil(half * limits.well_weight));
  z_lo_ = black + margin;
  z_hi_ = sat - margin;
  CHECK(z_lo_ < z_hi_);
  channels_ = response.channels();
  x_.resize(channels_);
  for (int c = 0; c < channels_; ++c) {
    x_[c].resize(response.levels);
    for (int z = 0; z < response.levels; ++z) x_[c][z] = std::exp(response.log_inverse[c][z]);
  }
  next_s_ = std::clamp(limits.meter_s, limits.min_s, limits.max_s);
}

bool AdaptiveBracket::Add(const cv::Mat& frame, double exposure_s) {
  if (frame.channels() != channels_ || (frame.depth() != CV_8U && frame.depth() != CV_16U) ||
      !frame.isContinuous())
    throw InputError("frame", "channels",
                     "expected a continuous 8- or 16-bit frame with the response's channels");
  const int64_t n = int64_t(frame.total()) * channels_;
  if (covered_.empty()) {
    covered_.assign(n, 0);
    estimate_.assign(n, 0.f);
    lower_.assign(n, 0.f);
    upper_.assign(n, kInf);
  } else if (int64_t(covered_.size()) != n) {
    throw InputError("frame", "size", "expected every frame of a bracket to have one size");
  }
  const int black = response_.black_level, sat = response_.saturation_level;
  const int z_est = black + (z_lo_ - black) / 2;  // below this, noise dominates the value
  const double inv_t = 1.0 / exposure_s;
  int64_t newly = 0;
  for (int64_t i = 0; i < n; ++i) {
    const int c = int(i % channels_);
    const int z = std::min(SampleAt(frame, i), response_.levels - 1);
    const auto& x = x_[c];
    if (z >= z_lo_ && z <= z_hi_) {
      newly += !covered_[i];
      covered_[i] = 1;
      estimate_[i] = float(x[z] * inv_t);
    } else if (z > z_hi_) {
      lower_[i] = std::max(lower_[i], float(x[z_hi_] * inv_t));
      if (z < sat && estimate_[i] == 0) estimate_[i] = float(x[z] * inv_t);
    } else {
      upper_[i] = std::min(upper_[i], float(x[z_lo_] * inv_t));
      if (z > z_est && estimate_[i] == 0) estimate_[i] = float(x[z] * inv_t);
    }
  }
  shortest_taken_ = taken_ ? std::min(shortest_taken_, exposure_s) : exposure_s;
  longest_taken_ = taken_ ? std::max(longest_taken_, exposure_s) : exposure_s;
  ++taken_;
  const bool keep = newly > 0;
  if (keep) {
    kept_.images.push_back(frame);
    kept_.exposure_s.push_back(exposure_s);
  }
  Plan();
  return keep;
}

int64_t AdaptiveBracket::Uncovered() const {
  float top = 0;
  for (size_t i = 0; i < covered_.size(); ++i) top = std::max({top, estimate_[i], lower_[i]});
  const double floor = top / limits_.dynamic_range;
  int64_t n = 0;
  for (size_t i = 0; i < covered_.size(); ++i) {
    if (covered_[i]) continue;
    const float v = estimate_[i] > 0 ? estimate_[i] : (lower_[i] > 0 ? lower_[i] : upper_[i]);
    n += lower_[i] > 0 || v >= floor;
  }
  return n;
}

void AdaptiveBracket::Plan() {
  next_s_ = 0;
  if (taken_ >= limits_.max_exposures) return;
  float top = 0;
  for (size_t i = 0; i < covered_.size(); ++i) top = std::max({top, estimate_[i], lower_[i]});
  const double floor = top / limits_.dynamic_range;
  // Shorter: the largest left end X_lo / E over samples over-exposed in every frame so far.
  double shorter = 0;
  // Longer: the smallest right end X_hi / E over samples under-exposed in every frame so far and
  // possibly above the floor.
  double longer = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < covered_.size(); ++i) {
    if (covered_[i]) continue;
    const int c = int(i % channels_);
    if (lower_[i] > 0 && upper_[i] == kInf) {
      const double e = estimate_[i] > 0 ? estimate_[i] : lower_[i];
      shorter = std::max(shorter, x_[c][z_lo_] / e);
    } else if (lower_[i] == 0) {
      const double e = estimate_[i] > 0 ? estimate_[i] : upper_[i];
      if (e >= floor && e > 0) longer = std::min(longer, x_[c][z_hi_] / e);
    }
  }
  constexpr double kStep = 1.05;  // the least change that counts as a new exposure
  if (shorter > 0 && shortest_taken_ > limits_.min_s * kStep) {
    next_s_ = std::max(limits_.min_s, std::min(shorter, shortest_taken_ / kStep));
    return;
  }
  if (std::isfinite(longer) && longest_taken_ < limits_.max_s / kStep)
    next_s_ = std::min(limits_.max_s, std::max(longer, longest_taken_ * kStep));
}

}  // namespace srf::acquire
