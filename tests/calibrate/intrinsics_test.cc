#include "calibrate/intrinsics.h"

#include <cmath>
#include <random>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/fs.h"

namespace srf::calibrate {
namespace {

const char* kOpenCvData = "/usr/share/doc/opencv-doc/examples/data";

// Real images no one here made: OpenCV's left*.jpg chessboards (9x6 inner corners, 640x480).
// Our intrinsics must reproduce calibrateCamera on the same detections.
TEST(Intrinsics, ReproducesOpenCvOnDebianChessboardImages) {
  ASSERT_TRUE(fs::exists(fs::path(kOpenCvData) / "left01.jpg"))
      << "opencv-doc is missing: scripts/install-deps installs it";
  const PatternSpec spec = PatternSpec::Parse("chessboard:9x6:0.025", "test");
  std::vector<Detection> dets;
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> img;
  for (int i = 1; i <= 14; ++i) {
    const fs::path p = fs::path(kOpenCvData) / fmt::format("left{:02}.jpg", i);
    if (!fs::exists(p)) continue;
    const cv::Mat m = cv::imread(p.string(), cv::IMREAD_GRAYSCALE);
    dets.push_back(DetectPattern(m, spec, p.filename().string()));
    if (dets.back().ok) {
      obj.push_back(TargetPoints(spec, dets.back().ids));
      img.push_back(dets.back().corners);
    }
  }
  ASSERT_GE(obj.size(), 10u);
  cv::Mat K, dist;
  std::vector<cv::Mat> rv, tv;
  const double cv_rms = cv::calibrateCamera(obj, img, cv::Size(640, 480), K, dist, rv, tv);

  IntrinsicsOptions o;
  o.outlier_factor = 1e9;  // same images as OpenCV
  const IntrinsicsResult r = CalibrateIntrinsics(dets, spec, 640, 480, o);
  RecordProperty("rms_ours", std::to_string(r.rms_px));
  RecordProperty("rms_opencv", std::to_string(cv_rms));
  EXPECT_NEAR(r.rms_px / cv_rms, 1.0, 0.02);
  EXPECT_LE(r.rms_px, cv_rms * (1 + 1e-6));  // the same objective: Ceres never ends above OpenCV
  EXPECT_NEAR(r.camera.fx() / K.at<double>(0, 0), 1.0, 0.005);
  EXPECT_NEAR(r.camera.fy() / K.at<double>(1, 1), 1.0, 0.005);
  EXPECT_GT(r.stddev[0], 0.0);
  EXPECT_LT(r.stddev[0], 0.01 * r.camera.fx());
}

// Synthetic views of a chessboard from a known camera with 0.3 px corner noise.
struct Synthetic {
  CameraIntrinsics truth;
  std::vector<Detection> dets;
};

Synthetic MakeSynthetic(int n_views, double noise_px, uint64_t seed) {
  Synthetic s;
  s.truth.width = 1360;
  s.truth.height = 1032;
  s.truth.params = {1500, 1502, 681.5, 514.0, -0.18, 0.07, 0.0008, -0.0005, -0.01};
  const PatternSpec spec = PatternSpec::Parse("chessboard:9x6:0.03", "t");
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0, noise_px);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<int> ids(54);
  for (int i = 0; i < 54; ++i) ids[i] = i;
  const auto X = TargetPoints(spec, ids);
  for (int v = 0; v < n_views; ++v) {
    // Board 0.6-1.0 m ahead, anywhere across the field of view, tilted up to ~40 degrees.
    const Eigen::Vector3d axis(u(rng), u(rng), 0.2 * u(rng));
    const Eigen::Quaterniond q(Eigen::AngleAxisd(0.7 * std::abs(u(rng)), axis.normalized()));
    const Rigid3d cam_from_target(
        q, Eigen::Vector3d(0.26 * u(rng) - 0.12, 0.2 * u(rng) - 0.075, 0.8 + 0.2 * u(rng)));
    Detection d;
    d.image = fmt::format("view{}", v);
    d.ok = true;
    for (int i = 0; i < 54; ++i) {
      Eigen::Vector2d uv;
      s.truth.Project(cam_from_target * Eigen::Vector3d(X[i].x, X[i].y, 0), &uv);
      d.corners.emplace_back(float(uv.x() + noise(rng)), float(uv.y() + noise(rng)));
      d.ids.push_back(i);
    }
    s.dets.push_back(d);
  }
  return s;
}

TEST(Intrinsics, RecoversSyntheticTruthWithNoise) {
  Synthetic s = MakeSynthetic(25, 0.3, 11);
  const PatternSpec spec = PatternSpec::Parse("chessboard:9x6:0.03", "t");
  const IntrinsicsResult r = CalibrateIntrinsics(s.dets, spec, 1360, 1032, IntrinsicsOptions{});
  RecordProperty("fx_rel_error", std::to_string(r.camera.fx() / s.truth.fx() - 1));
  RecordProperty("rms", std::to_string(r.rms_px));
  RecordProperty("fx_stddev", std::to_string(r.stddev[0]));
  // 25 views of a 9x6 board at 0.3 px: the covariance gives sigma(fx) ~ 2.5 px (0.17%); the error
  // must be within 3 sigma and 0.5%. (The rig bundle adjustment, with many more views, is where
  // the 0.1% target applies.)
  EXPECT_LT(std::abs(r.camera.fx() - s.truth.fx()), 3 * r.stddev[0]);
  EXPECT_NEAR(r.camera.fx() / s.truth.fx(), 1.0, 5e-3);
  EXPECT_NEAR(r.camera.fy() / s.truth.fy(), 1.0, 5e-3);
  EXPECT_NEAR(r.camera.cx(), s.truth.cx(), 2.0);
  // 0.3 px per axis is 0.42 px per corner; the fit absorbs a little of it.
  EXPECT_NEAR(r.rms_px, 0.3 * std::sqrt(2.0), 0.03);
  EXPECT_TRUE(r.rejected.empty());
}

// The focal target (0.1 %, bench/suites.cc) at 0.3 px detection noise: 25 views leave sigma(fx) at
// about 0.17 %; it falls as 1/sqrt(views): 100 views give sigma about 0.09-0.10 % and errors of
// 0.042, 0.016, 0.038 % (seeds 31-33, measured once; the test runs seed 31, 17 s).
TEST(Intrinsics, FocalWithinATenthOfAPercentFromAHundredViewsAtThreeTenthsOfAPixel) {
  for (const uint64_t seed : {31}) {
    Synthetic s = MakeSynthetic(100, 0.3, seed);
    const PatternSpec spec = PatternSpec::Parse("chessboard:9x6:0.03", "t");
    const IntrinsicsResult r = CalibrateIntrinsics(s.dets, spec, 1360, 1032, IntrinsicsOptions{});
    const double err = r.camera.fx() / s.truth.fx() - 1, sigma = r.stddev[0] / s.truth.fx();
    std::printf("seed %d: focal error %.4f %%, sigma %.4f %%, RMS %.3f px\n", int(seed), 100 * err,
                100 * sigma, r.rms_px);
    EXPECT_LT(std::abs(err), 1e-3) << seed;
    EXPECT_LT(std::abs(err), 3 * sigma) << seed;
    EXPECT_LT(sigma, 1.2e-3) << seed;
    EXPECT_NEAR(r.rms_px, 0.3 * std::sqrt(2.0), 0.02) << seed;
  }
}

TEST(Intrinsics, RejectsAnOutlierImageAndSaysWhy) {
  Synthetic s = MakeSynthetic(12, 0.3, 12);
  std::mt19937 rng(1);
  std::normal_distribution<double> big(0, 6.0);
  for (auto& c : s.dets[4].corners) c += cv::Point2f(float(big(rng)), float(big(rng)));
  s.dets.push_back({"blank.png", false, "no complete 9x6 chessboard found", {}, {}});
  const IntrinsicsResult r =
      CalibrateIntrinsics(s.dets, PatternSpec::Parse("chessboard:9x6:0.03", "t"), 1360, 1032, {});
  ASSERT_EQ(r.rejected.size(), 2u);
  EXPECT_EQ(r.rejected[0].first, "blank.png");
  EXPECT_EQ(r.rejected[1].first, "view4");
  EXPECT_NE(r.rejected[1].second.find("outlier"), std::string::npos);
  EXPECT_NEAR(r.camera.fx() / s.truth.fx(), 1.0, 5e-3);
  EXPECT_NE(IntrinsicsToJson(r).find("\"rms\""), std::string::npos);
}

TEST(Intrinsics, TooFewImagesIsInputError) {
  Synthetic s = MakeSynthetic(2, 0.3, 13);
  EXPECT_THROW(
      CalibrateIntrinsics(s.dets, PatternSpec::Parse("chessboard:9x6:0.03", "t"), 1360, 1032, {}),
      InputError);
}

TEST(Pattern, CharucoDetectedUnderPerspective) {
  const PatternSpec spec = PatternSpec::Parse("charuco:7x5:0.04:0.03:DICT_4X4_50", "t");
  const cv::Mat board = DrawCharucoBoard(spec, 80);  // 560 x 400
  // A perspective view: map the board's corners to a skewed quadrilateral.
  const std::vector<cv::Point2f> src = {{0, 0}, {560, 0}, {560, 400}, {0, 400}};
  const std::vector<cv::Point2f> dst = {{90, 60}, {610, 95}, {575, 450}, {60, 420}};
  const cv::Mat H = cv::getPerspectiveTransform(src, dst);
  cv::Mat view;
  cv::warpPerspective(board, view, H, cv::Size(680, 520), cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                      cv::Scalar(255));
  const Detection d = DetectPattern(view, spec, "charuco");
  ASSERT_TRUE(d.ok) << d.reason;
  EXPECT_GE(d.corners.size(), 20u);  // 24 inner corners
  // Each detected corner sits where the homography puts the board's corner (pixels per metre
  // = 80 / 0.04 = 2000).
  const auto X = TargetPoints(spec, d.ids);
  double worst = 0;
  for (size_t i = 0; i < X.size(); ++i) {
    std::vector<cv::Point2f> in = {{X[i].x * 2000.f, X[i].y * 2000.f}}, out;
    cv::perspectiveTransform(in, out, H);
    worst = std::max(worst, double(cv::norm(out[0] - d.corners[i])));
  }
  EXPECT_LT(worst, 1.0) << "largest corner error in pixels";
  const Detection none = DetectPattern(cv::Mat(100, 100, CV_8UC1, cv::Scalar(255)), spec, "blank");
  EXPECT_FALSE(none.ok);
  EXPECT_NE(none.reason.find("markers"), std::string::npos);
}

TEST(Pattern, SpecParsingErrors) {
  EXPECT_EQ(PatternSpec::Parse("chessboard:9x6:0.025", "t").NumCorners(), 54);
  for (const char* bad : {"chessboard", "chessboard:9x6", "chessboard:9y6:0.1", "chessboard:9x6:-1",
                          "chessboard:9x6:abc", "circles:9x6:0.1", "charuco:5x5:0.04:0.05",
                          "charuco:5x5:0.04:0.03:DICT_NOPE", "chessboard:1x6:0.1"})
    EXPECT_THROW(PatternSpec::Parse(bad, "--pattern"), InputError) << bad;
}

}  // namespace
}  // namespace srf::calibrate
