#pragma once
// HDR from exposure brackets: camera response recovery (Debevec and Malik 1997) and merging.
//
// A pixel value Z of exposure time dt relates to irradiance E through the camera response f:
// Z = f(E dt). With g = ln f^-1, Debevec and Malik recover g at every level z by minimising
//   sum_{pixels i, exposures j} w(Z_ij) [g(Z_ij) - ln E_i - ln dt_j]^2
//     + lambda sum_z [w(z) g''(z)]^2,
// with g(z_mid) = 0 fixing the unknown scale (the result is radiance up to one factor per
// camera, which the caller may fix with a reference of known radiance). w is the hat weight,
// zero at both ends of the usable range [black, saturation].
//
// Merging takes, per pixel and channel, ln E = sum_j w(Z_j) (g(Z_j) - ln dt_j) / sum_j w(Z_j)
// with weights exactly zero for black and saturated values (OpenCV's MergeDebevec gives those a
// non-zero weight). A pixel with no usable exposure is not divided by zero: saturated in every
// exposure, it is clamped to the largest radiance the bracket can measure (g(saturation) at the
// shortest exposure); black in every exposure, it is set to 0; both are flagged in the mask.
// The merge sums in float from per-exposure tables of w (g - ln dt) and w, with one vectorised exp
// per sample: within 2e-6 relative of the same formula in double (tests/acquire/hdr_test.cc).

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "core/image.h"

namespace srf::acquire {

struct HdrOptions {
  int black_level = 0;        // values at or below this carry no information
  int saturation_level = -1;  // values at or above this are clipped; -1: the format's maximum
  double lambda = 20;         // smoothness weight of g'' (Debevec and Malik's lambda)
  int samples = 400;          // pixel samples used for response recovery
  uint64_t seed = 1;          // sample selection
  template <typename V>
  void Visit(V&& v) {
    v("black_level", black_level, "sensor values at or below this are black");
    v("saturation_level", saturation_level, "sensor values at or above this are clipped (-1: max)");
    v("lambda", lambda, "smoothness weight of the response recovery");
    v("samples", samples, "pixels sampled for response recovery");
    v("seed", seed, "seed of the sample selection");
  }
  std::string Check() const;
};

// One bracket: the same view under the same light at several exposure times. Images are CV_8U or
// CV_16U with 1 or 3 channels, all of one size and type.
struct Bracket {
  std::vector<cv::Mat> images;
  std::vector<double> exposure_s;
};

// g = ln f^-1 sampled at every level 0..levels-1, per channel.
struct ResponseCurve {
  int levels = 0;
  std::vector<std::vector<double>> log_inverse;  // [channel][level]
  int black_level = 0;
  int saturation_level = 0;
  int channels() const { return int(log_inverse.size()); }
  // The response of a linear sensor: g(z) = ln((z - black) / (saturation - black)).
  static ResponseCurve Linear(int levels, int channels, int black_level, int saturation_level);
};

// Recovers the response from one or more brackets of a camera. Throws InputError when the
// brackets are inconsistent (sizes, types, fewer than two exposures) or carry no usable pixels.
ResponseCurve RecoverResponse(const std::vector<Bracket>& brackets, const HdrOptions& options);

enum HdrFlag : uint8_t { kHdrOk = 0, kHdrSaturated = 1, kHdrBlack = 2 };

struct HdrResult {
  Image radiance;  // linear, channels RGB (from BGR input) or Y
  cv::Mat flags;   // CV_8UC1 per pixel: any channel saturated (1) or black (2) in every exposure
  int64_t saturated_pixels = 0, black_pixels = 0;
};

// The curve carries the black and saturation levels the weights use.
HdrResult MergeHdr(const Bracket& bracket, const ResponseCurve& response);

// The curve as JSON (response/<camera>.json) and back; the reader checks every size.
std::string ResponseToJson(const ResponseCurve& curve);
ResponseCurve ResponseFromJson(const std::string& text, const std::string& file);

}  // namespace srf::acquire
