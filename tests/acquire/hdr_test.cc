#include "acquire/hdr.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/photo.hpp>

#include "core/error.h"

namespace srf::acquire {
namespace {

// A synthetic camera: true response f(x) = x^(1/2.2) with a soft shoulder, x = E dt / full-well,
// Gaussian read noise and shot noise, quantized to `bits`.
struct SynthCamera {
  int bits = 12;
  double read_noise = 1.5;  // in levels
  int Respond(double x, std::mt19937& rng) const {
    const double maxv = (1 << bits) - 1;
    x = std::max(0.0, x);
    double y = std::pow(x / (1.0 + 0.15 * x), 1.0 / 2.2) * 1.15;
    std::normal_distribution<double> n(0.0, read_noise + 0.01 * std::sqrt(y * maxv));
    return int(std::clamp(std::round(y * maxv + n(rng)), 0.0, maxv));
  }
};

struct Scene {
  cv::Mat radiance;  // CV_64FC3, relative units
};

Scene MakeScene(int w, int h, uint64_t seed) {
  Scene s;
  s.radiance = cv::Mat(h, w, CV_64FC3);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      // Radiance over four decades, smoothly varying with some texture, per channel tints.
      const double base = std::pow(10.0, 4.0 * x / (w - 1) - 2.0) * (0.7 + 0.3 * u(rng));
      s.radiance.at<cv::Vec3d>(y, x) = {base * 0.6, base * (0.8 + 0.2 * y / h), base};
    }
  return s;
}

Bracket Capture(const Scene& s, const SynthCamera& cam, const std::vector<double>& times, int depth,
                uint64_t seed) {
  Bracket b;
  std::mt19937 rng(seed);
  for (double t : times) {
    cv::Mat m(s.radiance.rows, s.radiance.cols, CV_MAKETYPE(depth, 3));
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x)
        for (int c = 0; c < 3; ++c) {
          const int v = cam.Respond(s.radiance.at<cv::Vec3d>(y, x)[c] * t, rng);
          if (depth == CV_8U)
            m.at<cv::Vec3b>(y, x)[c] = uint8_t(v);
          else
            m.at<cv::Vec<uint16_t, 3>>(y, x)[c] = uint16_t(v);
        }
    b.images.push_back(m);
    b.exposure_s.push_back(t);
  }
  return b;
}

// Median relative error over pixels well exposed in some exposure, after fitting the one unknown
// scale factor (the median ratio) of a Debevec recovery. rgb: merged image in RGB order.
double MedianRelError(const Scene& s, const cv::Mat& rgb_or_bgr, bool is_bgr,
                      const cv::Mat& usable) {
  std::vector<double> ratios, errs;
  for (int y = 0; y < s.radiance.rows; ++y)
    for (int x = 0; x < s.radiance.cols; ++x) {
      if (!usable.at<uint8_t>(y, x)) continue;
      for (int c = 0; c < 3; ++c) {
        const double truth = s.radiance.at<cv::Vec3d>(y, x)[c];
        const double got = rgb_or_bgr.at<cv::Vec3f>(y, x)[is_bgr ? c : 2 - c];
        ratios.push_back(got / truth);
      }
    }
  std::vector<double> sorted = ratios;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double scale = sorted[sorted.size() / 2];
  for (double r : ratios) errs.push_back(std::abs(r / scale - 1.0));
  std::nth_element(errs.begin(), errs.begin() + errs.size() / 2, errs.end());
  return errs[errs.size() / 2];
}

cv::Mat WellExposedSomewhere(const Bracket& b, int lo, int hi) {
  cv::Mat ok(b.images[0].rows, b.images[0].cols, CV_8UC1, cv::Scalar(0));
  for (const auto& im : b.images)
    for (int y = 0; y < im.rows; ++y)
      for (int x = 0; x < im.cols; ++x) {
        bool all = true;
        for (int c = 0; c < 3; ++c) {
          const int v = im.depth() == CV_8U ? im.at<cv::Vec3b>(y, x)[c]
                                            : im.at<cv::Vec<uint16_t, 3>>(y, x)[c];
          all &= v > lo && v < hi;
        }
        if (all) ok.at<uint8_t>(y, x) = 1;
      }
  return ok;
}

cv::Mat ToMat(const Image& img) {
  cv::Mat m(img.height, img.width, CV_32FC3);
  std::memcpy(m.data, img.data.data(), img.data.size() * sizeof(float));
  return m;
}

TEST(Hdr, RecoversResponseAndRadiance12Bit) {
  const Scene s = MakeScene(160, 90, 3);
  const SynthCamera cam;
  const Bracket b = Capture(s, cam, {0.001, 0.004, 0.016, 0.064, 0.256}, CV_16U, 4);
  HdrOptions o;
  o.saturation_level = 4095;
  o.black_level = 4;
  const ResponseCurve r = RecoverResponse({b}, o);
  ASSERT_EQ(r.levels, 4096);
  const HdrResult m = MergeHdr(b, r);
  const double err = MedianRelError(s, ToMat(m.radiance), false, WellExposedSomewhere(b, 40, 4000));
  RecordProperty("median_rel_error", std::to_string(err));
  EXPECT_LT(err, 0.01) << "median relative radiance error";
  for (float v : m.radiance.data) ASSERT_TRUE(std::isfinite(v));
}

TEST(Hdr, BeatsOpenCvDebevecOn8Bit) {
  const Scene s = MakeScene(128, 64, 5);
  SynthCamera cam;
  cam.bits = 8;
  cam.read_noise = 0.6;
  const std::vector<double> times = {0.0005, 0.004, 0.032, 0.256};
  const Bracket b = Capture(s, cam, times, CV_8U, 6);
  HdrOptions o;
  o.saturation_level = 255;
  o.black_level = 1;
  const HdrResult ours = MergeHdr(b, RecoverResponse({b}, o));

  std::vector<float> tf(times.begin(), times.end());
  cv::Mat cv_response, cv_hdr;
  cv::createCalibrateDebevec()->process(b.images, cv_response, tf);
  cv::createMergeDebevec()->process(b.images, cv_hdr, tf, cv_response);
  const cv::Mat usable = WellExposedSomewhere(b, 5, 250);
  const double e_ours = MedianRelError(s, ToMat(ours.radiance), false, usable);
  const double e_cv = MedianRelError(s, cv_hdr, true, usable);
  RecordProperty("ours", std::to_string(e_ours));
  RecordProperty("opencv", std::to_string(e_cv));
  EXPECT_LT(e_ours, e_cv) << "ours " << e_ours << " vs OpenCV " << e_cv;
  EXPECT_LT(e_ours, 0.03);
}

// The merge of hdr.h in double precision, sample by sample: ln E = sum w (g - ln dt) / sum w,
// saturated everywhere: g(sat - 1) at the shortest exposure, black everywhere: 0.
struct Reference {
  std::vector<double> radiance;  // RGB (or Y), interleaved
  std::vector<uint8_t> flags;
};

Reference MergeInDouble(const Bracket& b, const ResponseCurve& r) {
  const int ch = b.images[0].channels(), n = int(b.images.size());
  const int64_t pixels = int64_t(b.images[0].total());
  const int black = r.black_level, sat = r.saturation_level;
  auto weight = [&](int z) {
    return z <= black || z >= sat ? 0.0 : std::min(z - black, sat - z) / (0.5 * (sat - black));
  };
  int shortest = 0;
  for (int j = 0; j < n; ++j)
    if (b.exposure_s[j] < b.exposure_s[shortest]) shortest = j;
  Reference out;
  out.radiance.resize(size_t(pixels) * ch);
  out.flags.assign(size_t(pixels), 0);
  for (int64_t p = 0; p < pixels; ++p)
    for (int c = 0; c < ch; ++c) {
      double num = 0, den = 0;
      bool any_sat = false;
      for (int j = 0; j < n; ++j) {
        const cv::Mat& m = b.images[j];
        const int v =
            m.depth() == CV_8U ? m.ptr<uint8_t>()[p * ch + c] : m.ptr<uint16_t>()[p * ch + c];
        const int z = std::min(v, r.levels - 1);
        num += weight(z) * (r.log_inverse[c][z] - std::log(b.exposure_s[j]));
        den += weight(z);
        any_sat |= z >= sat;
      }
      double e = 0;
      if (den > 0)
        e = std::exp(num / den);
      else if (any_sat)
        e = std::exp(r.log_inverse[c][sat - 1] - std::log(b.exposure_s[shortest]));
      if (den == 0) out.flags[p] |= any_sat ? kHdrSaturated : kHdrBlack;
      out.radiance[p * ch + (ch == 3 ? 2 - c : 0)] = e;
    }
  return out;
}

TEST(Hdr, MergeAgreesWithTheFormulaInDoublePrecision) {
  const Scene s = MakeScene(97, 41, 11);
  // Six exposures over the scene's range, and four long ones that saturate its bright end.
  for (const bool clipped : {false, true})
    for (const int depth : {CV_8U, CV_16U}) {
      SynthCamera cam;
      cam.bits = depth == CV_8U ? 8 : 12;
      const std::vector<double> times =
          clipped ? std::vector<double>{0.05, 0.2, 0.8, 3.2}
                  : std::vector<double>{0.0002, 0.001, 0.004, 0.016, 0.064, 0.256};
      const Bracket b = Capture(s, cam, times, depth, 12);
      HdrOptions o;
      o.saturation_level = (1 << cam.bits) - 1;
      o.black_level = 2;
      const ResponseCurve r = RecoverResponse({b}, o);
      const HdrResult got = MergeHdr(b, r);
      const Reference want = MergeInDouble(b, r);
      double max_rel = 0;
      int64_t flagged = 0;
      for (size_t i = 0; i < want.radiance.size(); ++i) {
        const double w = want.radiance[i], g = got.radiance.data[i];
        if (w == 0) {
          EXPECT_EQ(g, 0.f) << i;
          continue;
        }
        max_rel = std::max(max_rel, std::abs(g - w) / w);
      }
      for (int y = 0; y < s.radiance.rows; ++y)
        for (int x = 0; x < s.radiance.cols; ++x) {
          ASSERT_EQ(got.flags.at<uint8_t>(y, x), want.flags[size_t(y) * s.radiance.cols + x]);
          flagged += want.flags[size_t(y) * s.radiance.cols + x] != 0;
        }
      std::printf(
          "%d-bit, %zu exposures: max relative difference from the formula in double %.3g, %lld "
          "pixels flagged\n",
          cam.bits, times.size(), max_rel, (long long)flagged);
      // Float sums and a vectorised exp: a few float ulps of ln E, far below half precision (1e-3).
      EXPECT_LT(max_rel, 2e-5);
      if (clipped) {
        EXPECT_GT(flagged, 100) << "the bright end is saturated in every exposure";
        EXPECT_EQ(got.saturated_pixels, flagged);
      }
    }
}

TEST(Hdr, EverySaturatedOrBlackIsFlaggedNeverNan) {
  Bracket b;
  cv::Mat sat(4, 4, CV_16UC1, cv::Scalar(4095)), blk(4, 4, CV_16UC1, cv::Scalar(0));
  sat.at<uint16_t>(0, 0) = 0;  // one pixel black everywhere
  b.images = {sat, sat.clone(), sat.clone()};
  b.images[1].at<uint16_t>(0, 0) = 0;
  b.images[2].at<uint16_t>(0, 0) = 0;
  b.exposure_s = {0.001, 0.01, 0.1};
  const ResponseCurve lin = ResponseCurve::Linear(4096, 1, 0, 4095);
  const HdrResult m = MergeHdr(b, lin);
  EXPECT_EQ(m.saturated_pixels, 15);
  EXPECT_EQ(m.black_pixels, 1);
  EXPECT_EQ(m.flags.at<uint8_t>(0, 0), kHdrBlack);
  EXPECT_EQ(m.flags.at<uint8_t>(1, 1), kHdrSaturated);
  EXPECT_EQ(m.radiance.at(0, 0, 0), 0.f);
  // Clamped to the largest radiance the shortest exposure measures: (4094/4095) / 0.001.
  EXPECT_NEAR(m.radiance.at(1, 1, 0), 4094.0 / 4095.0 / 0.001, 1e-2);
  for (float v : m.radiance.data) EXPECT_TRUE(std::isfinite(v));
  EXPECT_THROW(RecoverResponse({b}, HdrOptions{}), InputError);
}

TEST(Hdr, LinearCurveMergeIsExactWithoutNoise) {
  Bracket b;
  for (double t : {0.001, 0.002, 0.004}) {
    cv::Mat m(1, 1, CV_16UC1);
    m.at<uint16_t>(0, 0) = uint16_t(std::lround(1000.0 * t / 0.001));
    b.images.push_back(m);
    b.exposure_s.push_back(t);
  }
  const HdrResult r = MergeHdr(b, ResponseCurve::Linear(65536, 1, 0, 65535));
  EXPECT_NEAR(r.radiance.at(0, 0, 0), 1000.0 / 65535.0 / 0.001, 1e-3);
}

TEST(Hdr, BadBracketsAreInputErrors) {
  Bracket one;
  one.images = {cv::Mat(2, 2, CV_16UC1, cv::Scalar(100))};
  one.exposure_s = {0.01};
  EXPECT_THROW(MergeHdr(one, ResponseCurve::Linear(65536, 1, 0, 65535)), InputError);
  Bracket mixed;
  mixed.images = {cv::Mat(2, 2, CV_16UC1), cv::Mat(3, 2, CV_16UC1)};
  mixed.exposure_s = {0.01, 0.02};
  EXPECT_THROW(MergeHdr(mixed, ResponseCurve::Linear(65536, 1, 0, 65535)), InputError);
  Bracket neg;
  neg.images = {cv::Mat(2, 2, CV_16UC1), cv::Mat(2, 2, CV_16UC1)};
  neg.exposure_s = {0.01, -1};
  EXPECT_THROW(MergeHdr(neg, ResponseCurve::Linear(65536, 1, 0, 65535)), InputError);
}

TEST(Hdr, ResponseJsonRoundTripAndHostileInput) {
  const ResponseCurve c = ResponseCurve::Linear(256, 3, 2, 250);
  const ResponseCurve back = ResponseFromJson(ResponseToJson(c), "r.json");
  EXPECT_EQ(back.levels, 256);
  EXPECT_EQ(back.log_inverse, c.log_inverse);
  EXPECT_THROW(ResponseFromJson("{", "r.json"), InputError);
  EXPECT_THROW(
      ResponseFromJson(R"({"format":"srfkit-response","format_version":1,"levels":1000000000})",
                       "r.json"),
      InputError);
  std::string short_curve = ResponseToJson(ResponseCurve::Linear(8, 1, 0, 7));
  short_curve.replace(short_curve.find("\"levels\":8"), 10, "\"levels\":9");
  EXPECT_THROW(ResponseFromJson(short_curve, "r.json"), InputError);
}

}  // namespace
}  // namespace srf::acquire
