// The suites of `srf bench`. Each measures its stage on data with a known answer and compares with
// the baseline the stage replaces, side by side in this process.

#include <chrono>
#include <cmath>
#include <functional>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "bench/fixtures.h"
#include "bench/harness.h"
#include "build/pca.h"
#include "calibrate/intrinsics.h"
#include "calibrate/scan_calibration.h"
#include "core/error.h"
#include "core/geometry.h"
#include "core/parallel.h"
#include "core/warp.h"
#include "render/impostor.h"
#include "sim/calib_objects.h"
#include "sim/target_captures.h"
#include "sim/truth_scan.h"
#include "tests/build/synthetic_reflectance.h"

namespace srf::bench {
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

// The calibration stage on the simulated rig: target and sphere captures rendered through the
// sensor, `srf calibrate SCAN` on them, errors against the simulator's truth, and the time of
// detection, rig BA and lamps; intrinsics of one camera from simulated hand-held views, ours
// against cv::calibrateCamera on the same detections.
void CalibrateScale(const BenchOptions& o, bool doll, SuiteReport* rep) {
  // Whole-stage runs are timed once: they write files and take long.
  auto once = [](const std::function<void()>& fn) {
    const auto a = std::chrono::steady_clock::now();
    fn();
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count();
  };
  const std::string tag = doll ? "doll" : "small";
  YAML::Node root =
      YAML::LoadFile(std::string(SRF_SOURCE_DIR) + "/configs/rigs/sim-" + tag + ".yaml");
  root["turntable"]["steps"] = doll ? 72 : 36;
  const std::string text = YAML::Dump(root);
  const fs::path base = fs::temp_directory_path() / fmt::format("srf_bench_calibrate_{}", tag);
  fs::remove_all(base);
  fs::create_directories(base);
  WriteFileAtomic(base / "rig.yaml", text);
  auto world = sim::SimWorld::FromRig(LoadRig(base / "rig.yaml"));
  const fs::path scan_dir = base / "scan";
  sim::TruthScanOptions none;
  none.hdr = none.backgrounds = none.calibration = none.masks = false;
  sim::WriteTruthScan(*world, text, scan_dir, none);
  const double t_capture = once([&] { sim::WriteTargetCaptures(*world, scan_dir); });
  rep->AddFigure(tag + ": simulated target and sphere captures", t_capture, "s");

  // Intrinsics of camera 2 from 20 hand-held views: detection, ours, OpenCV.
  const auto spec = calibrate::PatternSpec::Parse(
      fmt::format("chessboard:{}x{}:{}", root["target"]["cols"].as<int>(),
                  root["target"]["rows"].as<int>(), root["target"]["square_m"].as<double>()),
      "bench");
  const fs::path views = base / "intrinsics";
  sim::WriteIntrinsicsCaptures(*world, 2, views, 20, 7);
  std::vector<cv::Mat> images;
  images.reserve(20);
  for (int v = 0; v < 20; ++v)
    images.push_back(
        cv::imread((views / fmt::format("view_{:02}.png", v)).string(), cv::IMREAD_GRAYSCALE));
  std::vector<calibrate::Detection> dets(images.size());
  const double t_detect = MedianSeconds(o.repeats, [&] {
    ParallelFor(int64_t(images.size()), [&](int64_t i, int) {
      dets[i] = calibrate::DetectPattern(images[i], spec, fmt::format("view {}", i));
    });
  });
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> img;
  for (const auto& d : dets)
    if (d.ok) {
      obj.push_back(calibrate::TargetPoints(spec, d.ids));
      img.push_back(d.corners);
    }
  const CameraIntrinsics& truth2 = world->true_rig().cameras[2].intrinsics;
  calibrate::IntrinsicsOptions io;
  io.outlier_factor = 1e9;
  io.fix_k3 = true;
  calibrate::IntrinsicsResult ours;
  const double t_ours = MedianSeconds(o.repeats, [&] {
    ours = calibrate::CalibrateIntrinsics(dets, spec, truth2.width, truth2.height, io);
  });
  cv::Mat K, dist;
  const double t_cv = MedianSeconds(o.repeats, [&] {
    std::vector<cv::Mat> rv, tv;
    cv::calibrateCamera(obj, img, cv::Size(truth2.width, truth2.height), K, dist, rv, tv,
                        cv::CALIB_FIX_K3);
  });
  rep->AddFigure(tag + ": pattern detection, 20 images", t_detect, "s");
  rep->AddFigure(tag + ": intrinsics time ratio ours / cv::calibrateCamera", t_ours / t_cv, "x");
  rep->AddFigure(tag + ": intrinsics RMS", ours.rms_px, "px");
  rep->AddTarget(tag + ": intrinsics focal error (20 hand-held views)",
                 std::abs(ours.camera.fx() / truth2.fx() - 1), "", "<=", 0.001, "issue 6");

  // The rig stage with every camera's intrinsics known (the rig BA measured on its own).
  const fs::path intr = base / "true_intrinsics";
  for (const auto& cam : world->true_rig().cameras) {
    calibrate::IntrinsicsResult r;
    r.camera = cam.intrinsics;
    WriteFileAtomic(intr / (cam.id + ".json"), calibrate::IntrinsicsToJson(r));
  }
  calibrate::ScanCalibrationOptions so;
  so.intrinsics_dir = intr.string();
  so.target_height_m =
      sim::TargetPoseInAcq(*world->true_rig().target, world->config().target_pose).translation.z();
  calibrate::ScanCalibrationResult res;
  const double t_stage = once([&] { res = calibrate::CalibrateScan(scan_dir, so, true); });
  const sim::TruthComparison e = sim::CompareWithTruth(*world, res.rig);
  rep->AddFigure(tag + ": srf calibrate SCAN, whole stage", t_stage, "s");
  rep->AddFigure(tag + ": target detection", res.detection_s, "s");
  rep->AddFigure(tag + ": rig bundle adjustment", res.rig_ba_s, "s");
  rep->AddFigure(tag + ": lamps (sphere, highlights, arm model)", res.lamps_s, "s");
  rep->AddFigure(tag + ": target views used", double(res.detected), "views");
  rep->AddFigure(tag + ": reprojection RMS", res.ba.rms_px, "px");
  rep->AddTarget(tag + ": camera rotation error", e.rotation_deg, "deg", "<=", 0.05, "issue 6");
  rep->AddTarget(tag + ": camera centre error", 1e3 * e.centre_m, "mm", "<=", 0.5, "issue 6");
  rep->AddTarget(tag + ": lamp direction error", e.lamp_deg, "deg", "<=", 0.5, "issue 6");
  fs::remove_all(base);
}

void CalibrateSuite(const BenchOptions& o, SuiteReport* rep) {
  CalibrateScale(o, false, rep);
  if (o.doll) CalibrateScale(o, true, rep);
}

}  // namespace

const std::map<std::string, SuiteFn>& Suites() {
  static const std::map<std::string, SuiteFn> kSuites = {{"impostor", ImpostorSuite},
                                                         {"intrinsics", IntrinsicsSuite},
                                                         {"pca", PcaSuite},
                                                         {"calibrate", CalibrateSuite}};
  return kSuites;
}

}  // namespace srf::bench
