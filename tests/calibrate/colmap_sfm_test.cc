#include "calibrate/colmap_sfm.h"

#include <unistd.h>

#include <cstdlib>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "core/error.h"
#include "core/fs.h"
#include "core/rig.h"
#include "scan/layout.h"
#include "sim/truth_scan.h"

namespace srf::calibrate {
namespace {

// The small rig (6 cameras x 12 steps, 256 px) with one arm position (4 lamps, summed for the
// features anyway) around configs/scenes/graffiti.yaml, with the true calibration as
// calib/rig.json. The doll is not used: its parts are solids of revolution, and under lamps fixed
// to the room every table step looks alike, so the mapper poses its views as if the cameras hardly
// moved (measured: 59 of 72 registered, centres 833 mm RMS from the truth after alignment).
fs::path MakeGraffitiScan(const std::string& name) {
  YAML::Node root = YAML::LoadFile(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml");
  root["lamp_arm"]["positions"] = 1;
  root["sim"]["scene"] = "graffiti";
  const std::string text = YAML::Dump(root);
  // Named per process: two checkouts may run this suite at once.
  const fs::path dir = fs::temp_directory_path() / fmt::format("{}_{}", name, ::getpid());
  fs::remove_all(dir);
  const fs::path rig_file = fs::temp_directory_path() / (name + ".yaml");
  WriteFileAtomic(rig_file, text);
  auto world = sim::SimWorld::FromRig(LoadRig(rig_file));
  sim::TruthScanOptions o;
  o.backgrounds = o.masks = false;
  sim::WriteTruthScan(*world, text, dir, o);
  return dir;
}

TEST(ColmapSfm, AlignPointsRecoversASimilarity) {
  Similarity3d truth;
  truth.scale = 0.37;
  truth.rotation = Eigen::AngleAxisd(0.8, Eigen::Vector3d(1, -2, 0.5).normalized()).matrix();
  truth.translation = {0.1, -0.4, 2.0};
  std::vector<Eigen::Vector3d> src, dst;
  for (int i = 0; i < 7; ++i) {
    src.emplace_back(std::cos(i), std::sin(2.0 * i), 0.3 * i);
    dst.push_back(truth * src.back());
  }
  const Similarity3d s = AlignPoints(src, dst, "test");
  EXPECT_NEAR(s.scale, truth.scale, 1e-12);
  EXPECT_LT((s.rotation - truth.rotation).norm(), 1e-12);
  EXPECT_LT((s.translation - truth.translation).norm(), 1e-12);
  // Points on one line leave the rotation about it open.
  std::vector<Eigen::Vector3d> line = {{0, 0, 0}, {1, 1, 1}, {2, 2, 2}};
  EXPECT_THROW(AlignPoints(line, line, "test"), InputError);
}

TEST(ColmapSfm, TransformModelKeepsProjections) {
  ColmapModel m;
  ColmapImage im;
  im.id = 1;
  im.cam_from_world = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY())),
                              Eigen::Vector3d(0.2, -0.1, 3));
  m.images[1] = im;
  ColmapPoint p;
  p.id = 1;
  p.xyz = {0.5, 0.25, -0.5};
  m.points[1] = p;
  Similarity3d d;
  d.scale = 2.5;
  d.rotation = Eigen::AngleAxisd(1.1, Eigen::Vector3d(0, 0.6, 0.8)).matrix();
  d.translation = {1, 2, 3};
  const ColmapModel t = TransformModel(m, d);
  const Eigen::Vector3d a = im.cam_from_world * p.xyz;
  const Eigen::Vector3d b = t.images.at(1).cam_from_world * t.points.at(1).xyz;
  EXPECT_LT((a.hnormalized() - b.hnormalized()).norm(), 1e-12);
  EXPECT_NEAR(b.z() / a.z(), d.scale, 1e-12);
  EXPECT_LT((t.images.at(1).cam_from_world.Center() - d * im.cam_from_world.Center()).norm(),
            1e-12);
}

// A mapper model that went wrong as a whole (every view near a median of 846 mm, turned by 144
// deg) does not agree with the rig: the stage fails with the figures; one within the bounds
// agrees.
TEST(ColmapSfm, AResultFarFromTheRigDoesNotAgree) {
  ColmapSfmOptions o;
  ColmapSfmResult r;
  r.reference = "rig.yaml (nominal)";
  r.views = r.registered = r.inliers = 12;
  r.centre_median_mm = 846;
  r.rotation_mean_deg = 144;
  const std::string why = ColmapDisagreement(o, r);
  EXPECT_NE(why.find("846.0 mm"), std::string::npos) << why;
  EXPECT_NE(why.find("144.0 deg"), std::string::npos) << why;
  r.centre_median_mm = 5.6;
  EXPECT_NE(ColmapDisagreement(o, r), "");  // still turned by 144 deg
  r.rotation_mean_deg = 0.4;
  EXPECT_EQ(ColmapDisagreement(o, r), "");
  r.centre_median_mm = 30;
  EXPECT_NE(ColmapDisagreement(o, r).find("30.0 mm"), std::string::npos);
  o.mapper = false;
  EXPECT_EQ(ColmapDisagreement(o, r), "");
}

// COLMAP itself on the simulated scan (about a minute and a half on two cores).
TEST(ColmapSfm, CalibratesTheSimulatedScanAgainstTheTruth) {
  const fs::path dir = MakeGraffitiScan("srf_colmap_sfm_test");
  const std::string rig_digest = Sha256File(dir / layout::kCalibratedRig);
  ColmapSfmOptions o;
  const ColmapSfmResult r = ColmapCalibrateScan(dir, o, Force::kIfStale);
  ASSERT_FALSE(r.skipped);
  std::printf(
      "point_triangulator (true poses): %d points, %lld observations, %.3f px (COLMAP), %.3f px "
      "(ours); mapper: %d/%d views, %d models, %.3f px, scale %.4f, %d inliers, median %.2f mm, "
      "centres RMS %.2f mm max %.2f mm, rotation mean %.3f deg max %.3f deg; %.1f s\n",
      r.triangulated_points, static_cast<long long>(r.triangulated_observations),
      r.triangulated_error_px, r.triangulated_own_error_px, r.registered, r.views, r.models,
      r.mapper_error_px, r.acq_from_colmap.scale, r.inliers, r.centre_median_mm, r.centre_rms_mm,
      r.centre_max_mm, r.rotation_mean_deg, r.rotation_max_deg, r.seconds);
  EXPECT_EQ(r.reference, "calib/rig.json");
  EXPECT_EQ(r.views, 72);
  // Natural features against the true poses (measured 1963 points at 0.635 px).
  EXPECT_GT(r.triangulated_points, 1000);
  EXPECT_LT(r.triangulated_error_px, 1.0);
  // Our projection of COLMAP's keypoints: a wrong half-pixel shift adds about 0.7 px.
  EXPECT_NEAR(r.triangulated_own_error_px, r.triangulated_error_px, 0.05);
  EXPECT_LT(r.triangulated_pose_change_m, 1e-9);  // the poses are held
  // Free structure from motion aligned to the truth. The mapper is not deterministic over its
  // threads: runs measured (registered, agreeing, median, RMS and max over the agreeing, mean
  // rotation) 72, 64, 5.63 mm, 6.74 mm, 14.3 mm, 0.42 deg and 72, 69, 5.61 mm, 6.32 mm, 12.9
  // mm, 0.40 deg; before the refit on the agreeing views one run gave 259 mm RMS over all views
  // with one view turned by 120 deg.
  EXPECT_GE(r.registered, 66);
  EXPECT_LT(r.mapper_error_px, 1.0);
  EXPECT_GE(r.inliers, 60);
  EXPECT_LT(r.centre_median_mm, 25);
  EXPECT_LT(r.centre_rms_mm, 35);
  EXPECT_LT(r.rotation_mean_deg, 1.5);
  // The reference is kept; the report and the aligned model are written.
  EXPECT_FALSE(r.rig_written);
  EXPECT_EQ(Sha256File(dir / layout::kCalibratedRig), rig_digest);
  const auto rep = nlohmann::json::parse(ReadFile(dir / layout::kColmapReport));
  EXPECT_EQ(rep["mapper"]["registered"].get<int>(), r.registered);
  EXPECT_EQ(rep["triangulation"]["points"].get<int>(), r.triangulated_points);
  const ColmapModel aligned = ReadColmapText(dir / layout::kColmapSfm);
  EXPECT_EQ(int(aligned.images.size()), r.registered);
  // Unchanged inputs and options: up to date.
  EXPECT_TRUE(ColmapCalibrateScan(dir, o, Force::kIfStale).skipped);

  // Without colmap in PATH, a clear error naming the program, and the last run's output kept.
  const std::string path = std::getenv("PATH");
  setenv("PATH", "/nonexistent", 1);
  try {
    ColmapCalibrateScan(dir, o, Force::kAlways);
    ADD_FAILURE() << "ran without colmap";
  } catch (const RuntimeError& e) {
    EXPECT_NE(std::string(e.what()).find("'colmap'"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::exists(dir / layout::kColmapSfm / "images.txt"));
  setenv("PATH", path.c_str(), 1);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace srf::calibrate
