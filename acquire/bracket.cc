#include "acquire/bracket.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "core/check.h"
#include "core/error.h"
#include "core/parallel.h"

namespace srf::acquire {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
// A sample's state (bracket.h): 5 bits per bound's slot, so at most 31 frames a bracket.
constexpr int kSlotBits = 5, kMaxFrames = (1 << kSlotBits) - 1;
constexpr uint16_t kSlotMask = kMaxFrames;
constexpr int kLowerShift = 1, kUpperShift = 1 + kSlotBits;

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
  CHECK(limits.min_s > 0 && limits.max_s >= limits.min_s && limits.max_exposures >= 1 &&
        limits.max_exposures <= kMaxFrames);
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
  const int64_t pixels = int64_t(state_.size()) / channels;
  const int black = response_.black_level, sat = response_.saturation_level;
  const int top_level = response_.levels - 1, z_lo = z_lo_, z_hi = z_hi_;
  const int z_est = black + (z_lo - black) / 2;  // below this, noise dominates the value
  // This frame's bounds go to slot taken_ + 1 (Add has made room for them).
  const uint16_t slot = uint16_t(taken_ + 1);
  float* lower_c = lower_.data() + size_t(slot) * channels;
  float* upper_c = upper_.data() + size_t(slot) * channels;
  for (int c = 0; c < channels; ++c) {
    lower_c[c] = float(x_[c][z_hi] * inv_t);  // a clipped sample's radiance is at least this
    upper_c[c] = float(x_[c][z_lo] * inv_t);  // a dark one's at most this
  }
  // Chunks of at least 2^16 pixels: below that a thread costs more than it saves.
  const int chunks = int(std::min<int64_t>(NumChunks(pixels), std::max<int64_t>(1, pixels >> 16)));
  std::vector<PassResult> part(chunks);
  // The samples of pixels [p0, p1) into the accumulators `least` and `greatest` (a channel
  // each): with kChannels fixed they are local arrays the compiler keeps in registers, where a
  // vector's elements would be stored back at every sample (they might alias the state).
  auto samples = [&](int64_t p0, int64_t p1, auto& least, auto& greatest, PassResult& r) {
    const float* lower = lower_.data();
    const float* upper = upper_.data();
    uint16_t* state = state_.data();
    float* estimate = estimate_.data();
    float top = 0;
    int64_t newly = 0;
    for (int64_t p = p0; p < p1; ++p) {
      for (int c = 0; c < channels; ++c) {
        const int64_t i = p * channels + c;
        const int z = std::min(int(frame[i]), top_level);
        const bool well = z >= z_lo && z <= z_hi, over = z > z_hi, under = z < z_lo;
        const float value = float(x_[c][z] * inv_t);
        const uint16_t s0 = state[i];
        const bool k0 = s0 & 1;
        uint16_t lo_slot = (s0 >> kLowerShift) & kSlotMask;
        uint16_t up_slot = (s0 >> kUpperShift) & kSlotMask;
        float e = estimate[i], lo = lower[lo_slot * channels + c],
              up = upper[up_slot * channels + c];
        newly += well & !k0;
        const bool k = k0 | well;
        // lo = max(lo, lower_c), up = min(up, upper_c), keeping the slot of the bound chosen.
        const float lc = lower_c[c], uc = upper_c[c];
        const bool raise = over && lo < lc, drop = under && uc < up;
        lo = raise ? lc : lo;
        lo_slot = raise ? slot : lo_slot;
        up = drop ? uc : up;
        up_slot = drop ? slot : up_slot;
        // Well exposed: the estimate; clipped or dark but not lost: a first estimate.
        const bool first = e == 0 && ((over && z < sat) || (under && z > z_est));
        e = well || first ? value : e;
        state[i] = uint16_t(uint16_t(k) | lo_slot << kLowerShift | up_slot << kUpperShift);
        estimate[i] = e;
        top = std::max(top, std::max(e, lo));
        const bool open = !k;
        const bool all_over = open && lo > 0 && up == kInf, all_under = open && lo == 0;
        const float lo_or_e = e > 0 ? e : lo, up_or_e = e > 0 ? e : up;
        least[c] = std::min(least[c], all_over ? lo_or_e : kInf);
        greatest[c] = std::max(greatest[c], all_under ? up_or_e : 0.f);
      }
    }
    r.newly = newly;
    r.top = top;
  };
  auto run = [&](int t) {
    PassResult& r = part[t];
    r.least_over.assign(channels, kInf);
    r.greatest_under.assign(channels, 0.f);
    const int64_t p0 = pixels * t / chunks, p1 = pixels * (t + 1) / chunks;
    if constexpr (kChannels > 0) {
      float least[kChannels], greatest[kChannels];
      std::fill_n(least, kChannels, kInf);
      std::fill_n(greatest, kChannels, 0.f);
      samples(p0, p1, least, greatest, r);
      std::copy_n(least, kChannels, r.least_over.begin());
      std::copy_n(greatest, kChannels, r.greatest_under.begin());
    } else {
      samples(p0, p1, r.least_over, r.greatest_under, r);
    }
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
  if (state_.empty()) {
    state_.assign(n, 0);
    estimate_.assign(n, 0.f);
    lower_.assign(channels_, 0.f);  // slot 0: no bound
    upper_.assign(channels_, kInf);
  } else if (int64_t(state_.size()) != n) {
    throw InputError("frame", "size", "expected every frame of a bracket to have one size");
  }
  if (taken_ >= kMaxFrames)
    throw InputError("frame", "count",
                     fmt::format("expected at most {} frames in one bracket", kMaxFrames));
  lower_.resize(lower_.size() + channels_);
  upper_.resize(upper_.size() + channels_);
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
  const auto bound = [&](const std::vector<float>& bounds, size_t i, int shift) {
    return bounds[((state_[i] >> shift) & kSlotMask) * channels_ + i % channels_];
  };
  float top = 0;
  for (size_t i = 0; i < state_.size(); ++i)
    top = std::max({top, estimate_[i], bound(lower_, i, kLowerShift)});
  const double floor = top / limits_.dynamic_range;
  int64_t n = 0;
  for (size_t i = 0; i < state_.size(); ++i) {
    if (state_[i] & 1) continue;
    const float lower = bound(lower_, i, kLowerShift), upper = bound(upper_, i, kUpperShift);
    const float v = estimate_[i] > 0 ? estimate_[i] : (lower > 0 ? lower : upper);
    n += lower > 0 || v >= floor;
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
