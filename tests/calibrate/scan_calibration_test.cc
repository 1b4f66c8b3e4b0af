#include "calibrate/scan_calibration.h"

#include <unistd.h>

#include <cmath>
#include <functional>

#include <fmt/format.h>
#include <numbers>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "calibrate/intrinsics.h"
#include "core/error.h"
#include "scan/layout.h"
#include "scan/scan_folder.h"
#include "sim/calib_objects.h"
#include "sim/target_captures.h"
#include "sim/truth_scan.h"

namespace srf::calibrate {
namespace {

struct SimScan {
  fs::path dir;
  std::unique_ptr<sim::SimWorld> world;
  double target_height_m = 0;
};

// A scan folder with rig.yaml and the simulated target and sphere captures (through the sensor
// model), from sim-small with `steps` table steps and `edit` applied to the rig file.
SimScan MakeScan(const std::string& name, int steps,
                 const std::function<void(YAML::Node&)>& edit = {}) {
  YAML::Node root = YAML::LoadFile(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml");
  root["turntable"]["steps"] = steps;
  root["sim"]["samples_per_pixel"] = 1;
  if (edit) edit(root);
  const std::string text = YAML::Dump(root);
  SimScan s;
  // Named per process: two checkouts may run this suite at once.
  s.dir = fs::temp_directory_path() / fmt::format("{}_{}", name, ::getpid());
  fs::remove_all(s.dir);
  fs::create_directories(s.dir);
  // Beside the scan, per process too; read once (SimWorld resolves the scene from it), then gone.
  const fs::path rig_file = s.dir.string() + ".yaml";
  WriteFileAtomic(rig_file, text);
  fs::remove_all(s.dir);
  s.world = sim::SimWorld::FromRig(LoadRig(rig_file));
  fs::remove(rig_file);
  sim::TruthScanOptions none;
  none.hdr = none.backgrounds = none.calibration = none.masks = false;
  sim::WriteTruthScan(*s.world, text, s.dir, none);
  sim::WriteTargetCaptures(*s.world, s.dir);
  const Rig& rig = s.world->true_rig();
  s.target_height_m =
      sim::TargetPoseInAcq(*rig.target, s.world->config().target_pose).translation.z();
  return s;
}

// Per camera, `srf calibrate intrinsics` on simulated hand-held views of the target: writes
// DIR/<camera id>.json, the separate intrinsic calibration the rig adjustment starts from.
fs::path CalibrateCameras(SimScan& scan, int cameras, int views) {
  fs::path dir = scan.dir.string() + "_intrinsics";
  fs::remove_all(dir);
  const Rig& rig = scan.world->true_rig();
  const PatternSpec spec = PatternSpec::Parse(
      fmt::format("chessboard:{}x{}:{}", rig.target->cols, rig.target->rows, rig.target->square_m),
      "test");
  IntrinsicsOptions io;
  io.fix_k3 = true;
  for (int c = 0; c < cameras; ++c) {
    const fs::path images = dir / ("images_" + rig.cameras[c].id);
    sim::WriteIntrinsicsCaptures(*scan.world, c, images, views, 100 + c);
    const IntrinsicsResult r = CalibrateIntrinsicsFromFolder(images.string(), spec, io);
    WriteFileAtomic(dir / (rig.cameras[c].id + ".json"), IntrinsicsToJson(r));
  }
  return dir;
}

// The simulator's true intrinsics as camera.json files: the rig stage measured on its own, as
// if every camera's intrinsics had come from an exact separate calibration.
fs::path TrueIntrinsics(SimScan& scan) {
  fs::path dir = scan.dir.string() + "_intrinsics";
  fs::remove_all(dir);
  for (const auto& cam : scan.world->true_rig().cameras) {
    IntrinsicsResult r;
    r.camera = cam.intrinsics;
    WriteFileAtomic(dir / (cam.id + ".json"), IntrinsicsToJson(r));
  }
  return dir;
}

TEST(ScanCalibration, RecoversTheSimulatedRigFromItsCaptures) {
  SimScan scan = MakeScan("srf_scan_calibration_test", 24,
                          [](YAML::Node& root) { root["lamp_arm"]["positions"] = 3; });
  ScanCalibrationOptions o;
  o.target_height_m = scan.target_height_m;
  o.intrinsics_dir = TrueIntrinsics(scan).string();
  const ScanCalibrationResult r = CalibrateScan(scan.dir, o, Force::kIfStale);
  ASSERT_FALSE(r.skipped);
  ASSERT_TRUE(r.lamps_calibrated);
  const sim::TruthComparison e = sim::CompareWithTruth(*scan.world, r.rig);
  RecordProperty("rot_deg", std::to_string(e.rotation_deg));
  RecordProperty("centre_mm", std::to_string(1e3 * e.centre_m));
  RecordProperty("lamp_deg", std::to_string(e.lamp_deg));
  RecordProperty("rms_px", std::to_string(r.ba.rms_px));
  RecordProperty("focal_rel", std::to_string(e.focal_rel));
  std::printf(
      "rig from images: rot %.4f deg, centre %.3f mm, focal %.4f%%, lamp %.3f deg, RMS "
      "%.3f px, sphere rim RMS %.3f px, %d/%d targets found\n",
      e.rotation_deg, 1e3 * e.centre_m, 100 * e.focal_rel, e.lamp_deg, r.ba.rms_px,
      r.lamps.rim_rms_px, r.detected, r.images);
  EXPECT_LT(e.focal_rel, 1e-12);  // held at the given intrinsics
  EXPECT_GT(r.detected, 36);
  EXPECT_LT(r.ba.rms_px, 0.3);
  EXPECT_LT(e.rotation_deg, 0.05);
  EXPECT_LT(e.centre_m, 0.5e-3);
  EXPECT_LT(e.lamp_deg, 0.5);
  // The sphere's centre from its silhouette, against the simulator's perturbed one.
  const Eigen::Vector3d true_centre = scan.world->true_rig().mirror_sphere->center_m;
  EXPECT_LT((r.lamps.centre - true_centre).norm(), 3e-4);

  // What the stage wrote, and that it is skipped when nothing changed.
  const CalibratedRig back = LoadCalibratedRig(scan.dir / layout::kCalibratedRig);
  EXPECT_EQ(back.NumViews(), r.rig.NumViews());
  const auto report = nlohmann::json::parse(ReadFile(scan.dir / layout::kCalibReport));
  EXPECT_EQ(report["cameras"].size(), r.rig.cameras.size());
  EXPECT_TRUE(report["lamps"]["arm_model_used"].get<bool>());
  EXPECT_GE(report["rejected"].size(), 1u);  // steps where the board faces away
  EXPECT_FALSE(ReadPng(scan.dir / layout::kCalibResiduals).empty());
  EXPECT_TRUE(fs::exists(scan.dir / layout::kColmapModel / "images.txt"));
  EXPECT_NE(ReadFile(scan.dir / layout::kCeresReport).find("Solver Summary"), std::string::npos);
  EXPECT_TRUE(CalibrateScan(scan.dir, o, Force::kIfStale).skipped);

  // Without the target's height the table top comes from the sphere resting on it (its centre
  // one radius above): the same rig, origin included, as with the true height given.
  ScanCalibrationOptions from_sphere = o;
  from_sphere.target_height_m = -1;
  const ScanCalibrationResult a = CalibrateScan(scan.dir, from_sphere, Force::kIfStale);
  ASSERT_FALSE(a.skipped);  // an option changed
  EXPECT_EQ(a.table_top_source, "mirror sphere");
  EXPECT_NEAR(a.target_height_m, scan.target_height_m, 3e-4);
  const sim::TruthComparison ea = sim::CompareWithTruth(*scan.world, a.rig);
  std::printf("table top from the sphere: corner 0 at %.2f mm (true %.2f), centre %.3f mm\n",
              1e3 * a.target_height_m, 1e3 * scan.target_height_m, 1e3 * ea.centre_m);
  EXPECT_LT(ea.rotation_deg, 0.05);
  EXPECT_LT(ea.centre_m, 0.5e-3);
  EXPECT_LT(ea.lamp_deg, 0.5);
  fs::remove_all(scan.dir);
  fs::remove_all(o.intrinsics_dir);
}

// The intrinsics path: srf calibrate intrinsics on simulated hand-held views per camera, read
// back through --intrinsics-dir. At 256 x 256 pixels and an 18 degree field of view the focal
// length is the weak part (it trades against the board's distance).
TEST(ScanCalibration, IntrinsicsFromHandHeldViewsOfTheTarget) {
  SimScan scan = MakeScan("srf_scan_calibration_intr", 1,
                          [](YAML::Node& root) { root["lamp_arm"]["positions"] = 1; });
  const fs::path dir = CalibrateCameras(scan, 2, 20);
  for (int c = 0; c < 2; ++c) {
    const auto& cam = scan.world->true_rig().cameras[c];
    const CameraIntrinsics k = LoadCameraJson(dir / (cam.id + ".json"));
    const double focal = std::abs(k.fx() / cam.intrinsics.fx() - 1);
    RecordProperty("focal_rel_" + cam.id, std::to_string(focal));
    std::printf("%s: focal %.4f%%, cx %.3f px, cy %.3f px off\n", cam.id.c_str(), 100 * focal,
                k.cx() - cam.intrinsics.cx(), k.cy() - cam.intrinsics.cy());
    EXPECT_LT(focal, 0.006);
    EXPECT_LT(std::abs(k.cx() - cam.intrinsics.cx()), 3.0);
  }
  EXPECT_THROW(LoadCameraJson(dir / "nope.json"), InputError);
  WriteFileAtomic(dir / "bad.json", R"({"format": "srfkit-camera", "format_version": 1})");
  EXPECT_THROW(LoadCameraJson(dir / "bad.json"), InputError);
  fs::remove_all(dir);
  fs::remove_all(scan.dir);
}

TEST(ScanCalibration, TooFewStepsFailWithAReason) {
  SimScan scan = MakeScan("srf_scan_calibration_few", 3,
                          [](YAML::Node& root) { root["lamp_arm"]["positions"] = 1; });
  ScanCalibrationOptions o;
  o.target_height_m = scan.target_height_m;
  try {
    CalibrateScan(scan.dir, o, Force::kIfStale);
    FAIL() << "expected a degeneracy error";
  } catch (const RuntimeError& e) {
    EXPECT_NE(std::string(e.what()).find("degenerate"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(scan.dir / layout::kCalibratedRig));
  fs::remove_all(scan.dir);
}

TEST(ScanCalibration, DetectionOrdersTheBoardByItsColours) {
  // A board image and the same image turned by 180 degrees give the same corner 0.
  SimScan scan = MakeScan("srf_scan_calibration_order", 1,
                          [](YAML::Node& root) { root["lamp_arm"]["positions"] = 1; });
  const Image img = ReadExr(scan.dir / layout::TargetImage("cam1", 0));
  const cv::Mat gray = ToneMapForDetection(img);
  const PatternSpec spec = PatternSpec::Parse("chessboard:9x6:0.02", "t");
  Detection a = DetectPattern(gray, spec, "a");
  ASSERT_TRUE(a.ok) << a.reason;
  ASSERT_TRUE(OrderChessboardCorners(gray, spec, &a));
  cv::Mat turned;
  cv::rotate(gray, turned, cv::ROTATE_180);
  Detection b = DetectPattern(turned, spec, "b");
  ASSERT_TRUE(b.ok) << b.reason;
  ASSERT_TRUE(OrderChessboardCorners(turned, spec, &b));
  const cv::Point2f b0(float(gray.cols - 1) - b.corners[0].x,
                       float(gray.rows - 1) - b.corners[0].y);
  EXPECT_LT(cv::norm(a.corners[0] - b0), 0.5);
  // And corner 0 is where the simulator put the target's origin.
  const Rig& rig = scan.world->true_rig();
  const Rigid3d cam_from_target =
      scan.world->CamFromAcq(1, 0) *
      sim::TargetPoseInAcq(*rig.target, scan.world->config().target_pose);
  Eigen::Vector2d uv;
  ASSERT_TRUE(rig.cameras[1].intrinsics.Project(cam_from_target * Eigen::Vector3d::Zero(), &uv));
  EXPECT_LT((uv - Eigen::Vector2d(a.corners[0].x, a.corners[0].y)).norm(), 0.5);
  fs::remove_all(scan.dir);
}

}  // namespace
}  // namespace srf::calibrate
