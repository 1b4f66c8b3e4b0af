#include "sim/sensor.h"

#include <cmath>
#include <iostream>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

namespace srf::sim {
namespace {

Image Constant(int w, int h, float r, float g, float b) {
  Image img(w, h, 3);
  for (size_t p = 0; p < img.pixels(); ++p) {
    img.data[3 * p] = r;
    img.data[3 * p + 1] = g;
    img.data[3 * p + 2] = b;
  }
  return img;
}

TEST(Sensor, ResponseCurvesInvert) {
  for (ResponseKind k : {ResponseKind::kLinear, ResponseKind::kGamma, ResponseKind::kTable}) {
    SensorConfig c;
    c.response = k;
    c.table_x = {0, 0.2, 0.6, 1};
    c.table_y = {0, 0.45, 0.8, 1};
    const Sensor s(c, 12);
    for (double x : {0.0, 0.01, 0.2, 0.5, 0.9, 1.0})
      EXPECT_NEAR(s.InverseResponse(s.Response(x)), x, 1e-12);
    EXPECT_DOUBLE_EQ(s.Response(1.0), 1.0);
  }
  SensorConfig c;
  EXPECT_NEAR(Sensor(c, 12).Response(0.5), std::pow(0.5, 1 / 2.2), 1e-12);  // non-linear
}

// ExposeRaw quantises through the thresholds where the DN steps (no pow a sample). The judge is
// the chain itself, evaluated directly: equal at and beside every step, for every curve, black
// level and bit depth, and at random signals below zero, in range and saturated.
TEST(Sensor, TabulatedDnIsTheChainsDnAtEveryStep) {
  int64_t checked = 0;
  for (ResponseKind k : {ResponseKind::kLinear, ResponseKind::kGamma, ResponseKind::kTable})
    for (int depth : {8, 12, 16})
      for (double black : {0.0, 0.02, 0.1}) {
        SensorConfig c;
        c.response = k;
        c.gamma = 2.2;
        c.black_level = black;
        c.table_x = {0, 0.2, 0.6, 1};
        c.table_y = {0, 0.45, 0.8, 1};
        const Sensor s(c, depth);
        const double span = s.MaxDn() - s.BlackDn();
        const int stride = depth == 16 ? 7 : 1;  // every 7th of 65,535 steps: 1 s, not 7
        for (int dn = 0; dn < int(s.MaxDn()); dn += stride) {
          // Where the DN steps from dn to dn + 1, by the inverse curve, and 40 doubles either side.
          double x = s.InverseResponse((dn + 0.5 - s.BlackDn()) / span);
          if (!(x > 0 && x < 1)) continue;
          for (int i = 0; i < 40; ++i) x = std::nextafter(x, 0.0);
          for (int i = 0; i < 81; ++i, x = std::nextafter(x, 2.0), ++checked)
            ASSERT_EQ(s.DnOfSignalFromTable(x), s.DnOfSignal(x))
                << "curve " << int(k) << ", " << depth << " bits, black " << black << ", x " << x;
        }
        std::mt19937_64 rng(uint64_t(depth) * 7 + uint64_t(k));
        std::uniform_real_distribution<double> u(-0.1, 1.1);
        for (int i = 0; i < 20000; ++i, ++checked) {
          const double x = u(rng);
          ASSERT_EQ(s.DnOfSignalFromTable(x), s.DnOfSignal(x)) << x;
        }
        for (double x : {-1.0, 0.0, std::numeric_limits<double>::denorm_min(), 1e-300, 0.5, 1.0,
                         std::nextafter(1.0, 0.0), 1.5, 1e9})
          EXPECT_EQ(s.DnOfSignalFromTable(x), s.DnOfSignal(x)) << x;
      }
  EXPECT_GT(checked, 5000000);
}

TEST(Sensor, ExposeAndInvertReturnsRadianceWithinTheNoise) {
  SensorConfig c;  // gamma 2.2, shot and read noise, 12 bits, black level
  const Sensor s(c, 12);
  const double t = 0.004, gain = 3;
  PixelFormatInfo rgb16;
  ASSERT_TRUE(ParsePixelFormat("RGB16", &rgb16));
  for (double L : {0.02, 0.1, 0.5, 1.0}) {
    const cv::Mat dn = s.Expose(Constant(64, 64, float(L), float(L), float(L)), t, gain, rgb16, 42);
    ASSERT_EQ(dn.type(), CV_16UC3);
    const double sigma = s.RadianceSigma(L, t, gain);
    int within = 0;
    double sum = 0;
    const int n = 64 * 64 * 3;
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 64 * 3; ++x) {
        const double est = s.RadianceFromDn(dn.ptr<uint16_t>(y)[x], t, gain);
        within += std::abs(est - L) <= 3 * sigma;
        sum += est;
      }
    const double mean = sum / n;
    std::cout << "[ figure ] sensor L=" << L << ": mean estimate " << mean << " (sigma " << sigma
              << "), " << 100.0 * within / n << " % within 3 sigma\n";
    EXPECT_GT(within, 0.99 * n) << L;
    // The mean of the estimates is within its standard error (plus the curvature bias of R^-1).
    EXPECT_NEAR(mean, L, 4 * sigma / std::sqrt(n) + 0.002 * L) << L;
  }
}

// The noise against its physics, not against the generator: on a flat field a linear sensor's
// electrons have the variance mean + read_noise^2 (Poisson shot noise, EMVA 1288's photon
// transfer), about normal well above 40 electrons, and no sample's noise tells of the next one's.
TEST(Sensor, NoiseHasThePhotonTransfersVarianceAndNoCorrelation) {
  SensorConfig c;
  c.response = ResponseKind::kLinear;  // the electrons come back from the DN, up to a 0.3 e step
  const Sensor s(c, 16);
  PixelFormatInfo rgb16;
  ASSERT_TRUE(ParsePixelFormat("RGB16", &rgb16));
  const double t = 0.001, per_radiance = c.electrons_per_radiance_s * t;
  const int w = 256, h = 256, n = w * h * 3;
  for (double mean_e : {20.0, 1000.0, 8000.0}) {
    const auto L = float(mean_e / per_radiance);
    const cv::Mat dn = s.Expose(Constant(w, h, L, L, L), t, 0, rgb16, 11);
    std::vector<double> e(n);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w * 3; ++x)
        e[size_t(y) * w * 3 + x] = s.RadianceFromDn(dn.ptr<uint16_t>(y)[x], t, 0) * per_radiance;
    double sum = 0, sq = 0;
    for (double v : e) sum += v;
    const double mean = sum / n;
    for (double v : e) sq += (v - mean) * (v - mean);
    const double var = sq / (n - 1), expected = mean_e + c.read_noise_e * c.read_noise_e;
    double lag = 0;  // successive samples of a row: channels of a pixel, then the next pixel
    int within1 = 0, within2 = 0;
    for (int i = 0; i < n; ++i) {
      if ((i + 1) % (w * 3) != 0) lag += (e[i] - mean) * (e[i + 1] - mean);
      within1 += std::abs(e[i] - mean) <= std::sqrt(var);
      within2 += std::abs(e[i] - mean) <= 2 * std::sqrt(var);
    }
    const double rho = lag / (n - h) / var;
    std::cout << "[ figure ] sensor noise at " << mean_e << " e: mean " << mean << ", variance "
              << var << " (model " << expected << "), lag-1 correlation " << rho << ", "
              << 100.0 * within1 / n << " % within 1 sigma\n";
    EXPECT_NEAR(mean, mean_e, 4 * std::sqrt(expected / n) + 0.5) << mean_e;
    EXPECT_NEAR(var / expected, 1.0, 0.03) << mean_e;
    EXPECT_LT(std::abs(rho), 0.015) << mean_e;
    if (mean_e >= 1000) {  // normal: 68.27 % within 1 sigma, 95.45 % within 2
      EXPECT_NEAR(double(within1) / n, 0.6827, 0.01) << mean_e;
      EXPECT_NEAR(double(within2) / n, 0.9545, 0.005) << mean_e;
    }
  }
}

TEST(Sensor, BlackSaturationAndBitDepth) {
  SensorConfig c;
  c.read_noise_e = 0;
  c.shot_noise = false;
  PixelFormatInfo f;
  ASSERT_TRUE(ParsePixelFormat("Mono16", &f));
  for (int bits : {8, 12, 16}) {
    const Sensor s(c, bits);
    const cv::Mat dark = s.Expose(Constant(8, 8, 0, 0, 0), 0.01, 0, f, 1);
    const cv::Mat bright = s.Expose(Constant(8, 8, 100, 100, 100), 0.01, 0, f, 1);
    ASSERT_EQ(dark.type(), CV_16UC1);
    EXPECT_EQ(dark.at<uint16_t>(3, 3), uint16_t(std::lround(c.black_level * ((1 << bits) - 1))));
    EXPECT_EQ(bright.at<uint16_t>(3, 3), (1 << bits) - 1);
  }
}

TEST(Sensor, NoiseIsSeededAndDeterministic) {
  const Sensor s(SensorConfig{}, 12);
  PixelFormatInfo f;
  ASSERT_TRUE(ParsePixelFormat("RGB16", &f));
  const Image img = Constant(32, 24, 0.3f, 0.2f, 0.1f);
  const cv::Mat a = s.Expose(img, 0.01, 0, f, 7), b = s.Expose(img, 0.01, 0, f, 7);
  const cv::Mat c = s.Expose(img, 0.01, 0, f, 8);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a, c, cv::NORM_INF), 0.0);
}

TEST(Sensor, BayerMosaicKeepsColour) {
  SensorConfig c;
  c.read_noise_e = 0;
  c.shot_noise = false;
  c.response = ResponseKind::kLinear;
  const Sensor s(c, 8);
  for (const char* name : {"BayerRG8", "BayerGB8", "BayerGR8", "BayerBG8"}) {
    PixelFormatInfo f;
    ASSERT_TRUE(ParsePixelFormat(name, &f));
    // Pure red light: after the mosaic and OpenCV's debayering the frame is red (BGR order):
    // R = black + 0.4 * (255 - black) = 105, G = B = black = 5.
    const cv::Mat bgr = s.Expose(Constant(16, 16, 0.4f, 0.f, 0.f), 0.01, 0, f, 1);
    ASSERT_EQ(bgr.type(), CV_8UC3) << name;
    const cv::Vec3b p = bgr.at<cv::Vec3b>(8, 8);
    EXPECT_NEAR(p[2], 105, 2) << name;
    EXPECT_LT(p[1], 20) << name;
    EXPECT_LT(p[0], 20) << name;
  }
}

}  // namespace
}  // namespace srf::sim
