#pragma once
// Adaptive exposure brackets: meter, then choose the fewest exposure times such
// that every sample (pixel and channel) that matters is well exposed in at least one of them.
//
// With the camera's response g = ln f^-1 (acquire/hdr.h), a sample of radiance E is well exposed
// at exposure t when its value z = f(E t) lies in [z_lo, z_hi], the levels where the merge's hat
// weight is at least `well_weight`; that is t in [X_lo / E, X_hi / E] with X = exp(g). Choosing
// the fewest t that hit every such interval is interval point cover, which the greedy choice
// solves exactly when the E are known: going shorter, place t at the left end X_lo / E of the
// dimmest sample still over-exposed; going longer, at the right end X_hi / E of the brightest
// sample still under-exposed. A sample clipped at saturation (or lost in black) only bounds E
// from one side, and the same rule with the bound gives the tiling step r = X_hi / X_lo.
//
// The sequence: the metering exposure first (kept when it makes any sample well exposed), then
// shorter exposures until nothing is over-exposed (or the camera's shortest is reached), then
// longer ones until every sample brighter than the floor E_top / dynamic_range is covered (or the
// longest, or max_exposures). E_top is the brightest radiance seen; samples below the floor are
// shadow or backdrop the capture does not promise to resolve. An exposure that makes no new
// sample well exposed is taken but not kept: it adds nothing to the merge.
//
//   AdaptiveBracket b(response, limits);
//   for (double t = b.Next(); t > 0; t = b.Next()) b.Add(Capture(t), t_as_applied);
//   Bracket kept = b.Kept();

#include <vector>

#include <opencv2/core/mat.hpp>

#include "acquire/hdr.h"

namespace srf::acquire {

struct AdaptiveLimits {
  double min_s = 1e-5, max_s = 1.0;  // the camera's exposure range
  int max_exposures = 6;             // most exposures taken per bracket
  double meter_s = 1e-3;             // the first (metering) exposure
  double dynamic_range = 500;        // floor: the brightest radiance over this
  double well_weight = 0.25;         // hat weight that counts as well exposed
};

class AdaptiveBracket {
 public:
  AdaptiveBracket(const ResponseCurve& response, const AdaptiveLimits& limits);
  // The exposure time to take next, or 0 when the bracket is complete.
  double Next() const { return next_s_; }
  // Adds the frame taken at exposure_s (the time the device applied). Returns true when the frame
  // is kept (it made some sample well exposed that no earlier kept frame did).
  bool Add(const cv::Mat& frame, double exposure_s);
  // The kept frames, in the order taken.
  const Bracket& Kept() const { return kept_; }
  int taken() const { return taken_; }
  // Samples that matter (at or above the floor) and are not well exposed in any kept frame.
  int64_t Uncovered() const;

 private:
  // What one pass over a frame gathers for the next decision (acquire/bracket.cc).
  struct PassResult;
  template <typename T, int kChannels>
  PassResult Pass(const T* frame, double inv_t);
  void Plan(const PassResult& pass);
  const ResponseCurve& response_;
  AdaptiveLimits limits_;
  int z_lo_ = 0, z_hi_ = 0;
  std::vector<std::vector<double>> x_;  // [channel][level] exp(g)
  int channels_ = 0;
  // Per sample: well exposed in a kept frame; best radiance estimate (0: none); bounds from
  // clipped observations (0 / infinity: none).
  std::vector<uint8_t> covered_;
  std::vector<float> estimate_, lower_, upper_;
  double shortest_taken_ = 0, longest_taken_ = 0;
  int taken_ = 0;
  double next_s_ = 0;
  Bracket kept_;
};

}  // namespace srf::acquire
