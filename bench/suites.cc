// The suites of `srf bench`. Each measures its stage on data with a known answer and compares with
// the baseline the stage replaces, side by side in this process.

#include <cmath>

#include <fmt/format.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "bench/fixtures.h"
#include "bench/harness.h"
#include "build/pca.h"
#include "calibrate/intrinsics.h"
#include "core/error.h"
#include "core/geometry.h"
#include "core/parallel.h"
#include "core/warp.h"
#include "render/impostor.h"
#include "tests/build/synthetic_reflectance.h"

namespace srf::bench {

void AcquireSuite(const BenchOptions& o, SuiteReport* rep);  // bench/acquire_suite.cc

namespace {

// Intrinsics on real images no one here made (Debian's opencv-doc chessboards): ours against
// cv::calibrateCamera on the same detections, accuracy and time.
void IntrinsicsSuite(const BenchOptions& o, SuiteReport* rep) {
  const fs::path dir = "/usr/share/doc/opencv-doc/examples/data";
  const auto spec = calibrate::PatternSpec::Parse("chessboard:9x6:0.025", "bench");
  std::vector<cv::Mat> images;
  std::vector<std::string> names;
  for (int i = 1; i <= 14; ++i) {
    const fs::path p = dir / fmt::format("left{:02}.jpg", i);
    if (fs::exists(p)) {
      images.push_back(cv::imread(p.string(), cv::IMREAD_GRAYSCALE));
      names.push_back(p.filename().string());
    }
  }
  if (images.empty())
    throw RuntimeError("bench intrinsics: opencv-doc images missing (scripts/install-deps)");
  std::vector<calibrate::Detection> dets(images.size());
  const double t_detect = MedianSeconds(o.repeats, [&] {
    ParallelFor(int64_t(images.size()), [&](int64_t i, int) {
      dets[i] = calibrate::DetectPattern(images[i], spec, names[i]);
    });
  });
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> img;
  for (const auto& d : dets)
    if (d.ok) {
      obj.push_back(calibrate::TargetPoints(spec, d.ids));
      img.push_back(d.corners);
    }
  calibrate::IntrinsicsOptions io;
  io.outlier_factor = 1e9;  // the same images as OpenCV
  calibrate::IntrinsicsResult ours;
  const double t_ours = MedianSeconds(
      o.repeats, [&] { ours = calibrate::CalibrateIntrinsics(dets, spec, 640, 480, io); });
  double cv_rms = 0;
  cv::Mat K, dist;
  const double t_cv = MedianSeconds(o.repeats, [&] {
    std::vector<cv::Mat> rv, tv;
    cv_rms = cv::calibrateCamera(obj, img, cv::Size(640, 480), K, dist, rv, tv);
  });
  rep->AddFigure("images with the pattern", double(obj.size()), "images");
  rep->AddFigure("detection time (all images)", t_detect, "s");
  rep->AddFigure("intrinsics time, ours (OpenCV init + Ceres + covariance)", t_ours, "s");
  rep->AddFigure("intrinsics time, cv::calibrateCamera", t_cv, "s");
  rep->AddFigure("time ratio ours / OpenCV", t_ours / t_cv, "x");
  rep->AddFigure("RMS ours", ours.rms_px, "px");
  rep->AddFigure("RMS OpenCV", cv_rms, "px");
  rep->AddTarget("intrinsics RMS vs OpenCV, relative difference",
                 std::abs(ours.rms_px / cv_rms - 1), "", "<=", 0.02, "issue 6");
  rep->AddTarget("focal length vs OpenCV, relative difference",
                 std::abs(ours.camera.fx() / K.at<double>(0, 0) - 1), "", "<=", 0.005, "issue 6");
}

// PCA compression on the synthetic textured, glossy sphere (tests/build/synthetic_reflectance.h).
void PcaSuite(const BenchOptions& o, SuiteReport* rep) {
  const int views = o.doll ? 6 : 3, lamps = o.doll ? 60 : 24, size = o.doll ? 256 : 128;
  std::vector<build::testing::SyntheticView> data;
  for (int v = 0; v < views; ++v)
    data.push_back(build::testing::MakeSphereView(size, size, lamps, v));
  for (double target : {0.05, 0.01, 0.002}) {
    build::PcaOptions po;
    po.pca_error = target;
    build::PcaReport report;
    report.options = po;
    const double t = MedianSeconds(o.repeats, [&] {
      build::PcaReport r;
      for (const auto& d : data) {
        build::PcaViewStats st;
        build::CompressView(d.lamps, d.mask, po, &st);
        r.Add(st);
      }
      report = r;
    });
    const std::string tag = fmt::format("pca_error {}", target);
    rep->AddFigure(tag + ": compression ratio", report.total.Ratio(), "x");
    rep->AddFigure(tag + ": PSNR", report.total.Psnr(), "dB");
    rep->AddFigure(tag + ": blocks per second", double(report.total.blocks) / t, "blocks/s");
    if (target == 0.01) {
      rep->AddTarget("compression ratio at the default error target", report.total.Ratio(), "x",
                     ">=", 10, "issue 7 (paper: at least 10x)");
      rep->AddTarget("blocks missing the error target", double(report.total.target_missed_blocks),
                     "blocks", "<=", 0, "issue 7");
    }
  }
  rep->AddFigure("workload", double(views * lamps), "views x lamps (synthetic sphere)");
}

// The local impostor parameterization at the doll's scale, with the paper's Fig. 13 wave.
void ImpostorSuite(const BenchOptions& o, SuiteReport* rep) {
  const int n = o.doll ? 530000 : 100000;
  const render::ImpostorSurfels s = FibonacciSphereSurfels(n, 0.15, Eigen::Vector3d::Zero());
  SinusoidalWarp wave;
  wave.amplitude_m = 0.015;
  wave.wavelength_m = 0.12;
  const Warp warp({wave});
  render::ImpostorFrames frames;
  render::ImpostorStats stats;
  const double t = MedianSeconds(
      o.repeats, [&] { stats = render::ComputeImpostorFrames(warp, s, {}, &frames); });
  rep->AddFigure("surfels", n, "surfels");
  rep->AddFigure("impostor frames per second", n / t, "surfels/s");
  rep->AddFigure("fall-backs", double(stats.surfels - stats.regular), "surfels");
  rep->AddTarget("non-finite frames", double(stats.non_finite), "surfels", "<=", 0,
                 "issue 8 (never a NaN)");
}

}  // namespace

const std::map<std::string, SuiteFn>& Suites() {
  static const std::map<std::string, SuiteFn> kSuites = {{"acquire", AcquireSuite},
                                                         {"impostor", ImpostorSuite},
                                                         {"intrinsics", IntrinsicsSuite},
                                                         {"pca", PcaSuite}};
  return kSuites;
}

}  // namespace srf::bench
