#include "acquire/bracket.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/check.h"
#include "core/error.h"
#include "core/parallel.h"

namespace srf::acquire {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

}  // namespace

// Per channel, over the samples not yet well exposed in any frame: the least radiance (estimate,
// or lower bound) among those over-exposed in every frame so far, and the greatest (estimate, or
// upper bound) among those under-exposed in every frame so far; and over all samples the
// brightest estimate or lower bound. That is all Plan needs: its shorter exposure is the largest
// X_lo / E, which is X_lo over the least E, and its longer one the smallest X_hi / E over E at or
// above the floor, which is X_hi over the greatest E when that one is above the floor.
struct AdaptiveBracket::PassResult {
  int64_t newly = 0;  // samples well exposed for the first time
  float top = 0;
  std::vector<float> least_over, greatest_under;
};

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

// One pass over the frame's samples, pixel by pixel with the channels inside (kChannels: 1 or 3,
// 0 for any other count), updating each sample's state and gathering the pass's result. The
// updates are selects rather than branches (which way a sample goes is as good as random at the
// edges of objects and highlights), and the pixels are cut into contiguous chunks run side by
// side; the result is a sum, minima and maxima, the same for any cut.
template <typename T, int kChannels>
AdaptiveBracket::PassResult AdaptiveBracket::Pass(const T* frame, double inv_t) {
  const int channels = kChannels > 0 ? kChannels : channels_;
  const int64_t pixels = int64_t(covered_.size()) / channels;
  const int black = response_.black_level, sat = response_.saturation_level;
  const int top_level = response_.levels - 1, z_lo = z_lo_, z_hi = z_hi_;
  const int z_est = black + (z_lo - black) / 2;  // below this, noise dominates the value
  std::vector<const double*> x(channels);
  std::vector<float> lower_c(channels), upper_c(channels);
  for (int c = 0; c < channels; ++c) {
    x[c] = x_[c].data();
    lower_c[c] = float(x_[c][z_hi] * inv_t);  // a clipped sample's radiance is at least this
    upper_c[c] = float(x_[c][z_lo] * inv_t);  // a dark one's at most this
  }
  uint8_t* covered = covered_.data();
  float* estimate = estimate_.data();
  float* lower = lower_.data();
  float* upper = upper_.data();
  // Chunks of at least 2^16 pixels: below that a thread costs more than it saves.
  const int chunks = int(std::min<int64_t>(NumChunks(pixels), std::max<int64_t>(1, pixels >> 16)));
  std::vector<PassResult> part(chunks);
  auto run = [&](int t) {
    PassResult& r = part[t];
    r.least_over.assign(channels, kInf);
    r.greatest_under.assign(channels, 0.f);
    float top = 0;
    int64_t newly = 0;
    const int64_t p0 = pixels * t / chunks, p1 = pixels * (t + 1) / chunks;
    for (int64_t p = p0; p < p1; ++p) {
      for (int c = 0; c < channels; ++c) {
        const int64_t i = p * channels + c;
        const int z = std::min(int(frame[i]), top_level);
        const bool well = z >= z_lo && z <= z_hi, over = z > z_hi, under = z < z_lo;
        const float value = float(x[c][z] * inv_t);
        const uint8_t k0 = covered[i];
        float e = estimate[i], lo = lower[i], up = upper[i];
        newly += well & !k0;
        const uint8_t k = k0 | uint8_t(well);
        lo = over ? std::max(lo, lower_c[c]) : lo;
        up = under ? std::min(up, upper_c[c]) : up;
        // Well exposed: the estimate; clipped or dark but not lost: a first estimate.
        const bool first = e == 0 && ((over && z < sat) || (under && z > z_est));
        e = well || first ? value : e;
        covered[i] = k;
        estimate[i] = e;
        lower[i] = lo;
        upper[i] = up;
        top = std::max(top, std::max(e, lo));
        const bool open = !k;
        const bool all_over = open && lo > 0 && up == kInf, all_under = open && lo == 0;
        const float lo_or_e = e > 0 ? e : lo, up_or_e = e > 0 ? e : up;
        r.least_over[c] = all_over ? std::min(r.least_over[c], lo_or_e) : r.least_over[c];
        r.greatest_under[c] =
            all_under ? std::max(r.greatest_under[c], up_or_e) : r.greatest_under[c];
      }
    }
    r.newly = newly;
    r.top = top;
  };
  if (chunks == 1) {
    run(0);
  } else {
    ParallelForChunks(chunks, [&](int64_t b, int64_t e, int) {
      for (int64_t t = b; t < e; ++t) run(int(t));
    });
  }
  PassResult r = std::move(part[0]);
  for (int t = 1; t < chunks; ++t) {
    r.newly += part[t].newly;
    r.top = std::max(r.top, part[t].top);
    for (int c = 0; c < channels; ++c) {
      r.least_over[c] = std::min(r.least_over[c], part[t].least_over[c]);
      r.greatest_under[c] = std::max(r.greatest_under[c], part[t].greatest_under[c]);
    }
  }
  return r;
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
  const double inv_t = 1.0 / exposure_s;
  PassResult pass;
  const bool bytes = frame.depth() == CV_8U;
  if (channels_ == 3)
    pass = bytes ? Pass<uint8_t, 3>(frame.ptr<uint8_t>(), inv_t)
                 : Pass<uint16_t, 3>(frame.ptr<uint16_t>(), inv_t);
  else if (channels_ == 1)
    pass = bytes ? Pass<uint8_t, 1>(frame.ptr<uint8_t>(), inv_t)
                 : Pass<uint16_t, 1>(frame.ptr<uint16_t>(), inv_t);
  else
    pass = bytes ? Pass<uint8_t, 0>(frame.ptr<uint8_t>(), inv_t)
                 : Pass<uint16_t, 0>(frame.ptr<uint16_t>(), inv_t);
  shortest_taken_ = taken_ ? std::min(shortest_taken_, exposure_s) : exposure_s;
  longest_taken_ = taken_ ? std::max(longest_taken_, exposure_s) : exposure_s;
  ++taken_;
  const bool keep = pass.newly > 0;
  if (keep) {
    kept_.images.push_back(frame);
    kept_.exposure_s.push_back(exposure_s);
  }
  Plan(pass);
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

void AdaptiveBracket::Plan(const PassResult& pass) {
  next_s_ = 0;
  if (taken_ >= limits_.max_exposures) return;
  const double floor = pass.top / limits_.dynamic_range;
  // Shorter: the largest left end X_lo / E over samples over-exposed in every frame so far.
  double shorter = 0;
  // Longer: the smallest right end X_hi / E over samples under-exposed in every frame so far and
  // possibly above the floor.
  double longer = std::numeric_limits<double>::infinity();
  for (int c = 0; c < channels_; ++c) {
    const double least = pass.least_over[c], greatest = pass.greatest_under[c];
    if (least < kInf) shorter = std::max(shorter, x_[c][z_lo_] / least);
    if (greatest >= floor && greatest > 0) longer = std::min(longer, x_[c][z_hi_] / greatest);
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
