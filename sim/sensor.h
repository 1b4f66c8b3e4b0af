#pragma once
// The camera sensor model: radiance in, digital numbers out.
//
//   electrons  e  = Poisson(L * electrons_per_radiance_s * t) + Normal(0, read_noise_e)
//   signal     x  = e * 10^(gain_db / 20) / full_well_e, clipped at 1 (saturation)
//   response   y  = R(x) for x >= 0 (the camera's non-linear curve, R(0) = 0, R(1) = 1),
//                   y = x below zero so the noise around black stays visible
//   output     DN = round(black + y * (max_dn - black)), clamped to [0, max_dn],
//                   max_dn = 2^bit_depth - 1, black = black_level * max_dn
// The true curve R and its inverse are kept for tests (the HDR stage must recover R).
// Noise is drawn from a counter-based generator seeded per capture and per row, so a frame is
// byte-identical on every rerun and for every thread count.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "core/image.h"

namespace srf::sim {

enum class ResponseKind { kLinear, kGamma, kTable };

struct SensorConfig {
  double electrons_per_radiance_s = 2e6;  // photo-electrons per unit radiance per second
  double full_well_e = 20000;
  double read_noise_e = 4;    // standard deviation, electrons
  double black_level = 0.02;  // fraction of full scale
  bool shot_noise = true;
  ResponseKind response = ResponseKind::kGamma;
  double gamma = 2.2;                    // kGamma: R(x) = x^(1/gamma)
  std::vector<double> table_x, table_y;  // kTable: monotonic points from (0,0) to (1,1)

  std::string Check() const;  // empty when valid
};

// Sample layout of an output frame, from the GenICam pixel format.
enum class SampleLayout { kMono, kRgb, kBayerRG, kBayerGB, kBayerGR, kBayerBG };
struct PixelFormatInfo {
  SampleLayout layout = SampleLayout::kRgb;
  int container_bits = 16;  // 8 or 16
};
// Mono8, Mono16, RGB8, RGB16, BayerRG8, BayerGB8, BayerGR8, BayerBG8; false when unknown.
bool ParsePixelFormat(const std::string& name, PixelFormatInfo* info);

class Sensor {
 public:
  // bit_depth: significant bits (8, 12, 16); at most the container's bits.
  Sensor(SensorConfig config, int bit_depth);
  const SensorConfig& config() const { return config_; }
  int bit_depth() const { return bit_depth_; }
  double MaxDn() const { return max_dn_; }
  double BlackDn() const { return config_.black_level * max_dn_; }

  double Response(double x) const;         // R
  double InverseResponse(double y) const;  // R^-1
  // The noiseless DN of radiance L, and the radiance a DN stands for (inverse of that chain).
  double ExpectedDn(double radiance, double exposure_s, double gain_db) const;
  double RadianceFromDn(double dn, double exposure_s, double gain_db) const;
  // Standard deviation of the radiance estimate from one sample, from shot, read and
  // quantisation noise: sigma_e = sqrt(e + read^2 + q^2/12) electrons, q = one DN in electrons.
  double RadianceSigma(double radiance, double exposure_s, double gain_db) const;

  // Exposes a linear RGB image: returns CV_8U or CV_16U, 1 channel (mono) or 3 channels in BGR
  // order; Bayer layouts are sampled through the mosaic and then debayered by OpenCV, as a
  // camera back end delivers them. DN occupy the low bit_depth bits.
  cv::Mat Expose(const Image& radiance, double exposure_s, double gain_db,
                 const PixelFormatInfo& format, uint64_t seed) const;
  // The same exposure as the sensor reads it out: for a Bayer layout the mosaic itself (1
  // channel, what a camera sends), which Expose debayers; otherwise what Expose returns.
  cv::Mat ExposeRaw(const Image& radiance, double exposure_s, double gain_db,
                    const PixelFormatInfo& format, uint64_t seed) const;

  // The DN of a signal x (electrons x gain / full well): clamp(round(black + R(min(x, 1)) *
  // (max_dn - black)), 0, max_dn), the chain above, evaluated directly (R's pow for a gamma
  // curve) ...
  double DnOfSignal(double x) const;
  // ... and the same through the thresholds where the DN steps (ExposeRaw's way, no pow): equal
  // to DnOfSignal for every double x where the chain is monotonic in x, as it is for
  // a monotonic R (tests/sim/sensor_test.cc checks both at and beside every threshold).
  double DnOfSignalFromTable(double x) const;

  // For each DN step k (0 <= k < max_dn), the smallest signal x in (0, 1] whose DN exceeds k
  // (0 where every positive signal does, +infinity where none does), found by evaluating the
  // chain itself; and a grid over (0, 1) of the DN range each cell spans. Shared by sensors of
  // the same curve, black level and bit depth: a camera makes a sensor for every frame.
  struct Steps;

 private:
  SensorConfig config_;
  int bit_depth_;
  double max_dn_;
  std::shared_ptr<const Steps> steps_;
};

// 64-bit mixing (SplitMix64 finaliser, Steele et al. 2014): seeds derived from several values.
uint64_t MixSeed(uint64_t a, uint64_t b);

}  // namespace srf::sim
