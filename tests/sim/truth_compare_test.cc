#include "sim/truth_compare.h"

#include <unistd.h>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "scan/layout.h"
#include "scan/surfels_ply.h"
#include "sim/truth_scan.h"

namespace srf::sim {
namespace {

// A small rig's true silhouettes and calibration: nothing of the object lies outside its hull;
// cameras moved sideways by 4 mm put part of it outside, by about what the shift projects to.
// sim-small with 4 table steps and one arm position, its true calibration, the true
// silhouettes and one surfel.
struct SmallTruth {
  std::string rig_text;
  std::unique_ptr<SimWorld> world;
  CalibratedRig truth;
  std::vector<cv::Mat> masks;
  SurfelSet surfels;
};

SmallTruth MakeSmallTruth() {
  YAML::Node root = YAML::LoadFile(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml");
  root["turntable"]["steps"] = 4;
  root["lamp_arm"]["positions"] = 1;
  SmallTruth t;
  t.rig_text = YAML::Dump(root);
  t.world = SimWorld::FromRig(ParseRig(YAML::Load(t.rig_text), "small.yaml"));
  t.truth = TrueCalibration(*t.world);
  for (int v = 0; v < t.truth.NumViews(); ++v) {
    Image alpha;
    t.world->RenderView(t.truth.CameraOfView(v), t.truth.StepOfView(v), -1, false, &alpha);
    cv::Mat m(alpha.height, alpha.width, CV_8UC1);
    for (int i = 0; i < alpha.width * alpha.height; ++i)
      m.data[i] = alpha.data[size_t(i) * alpha.channels] > 0.5f ? 255 : 0;
    t.masks.push_back(m);
  }
  t.surfels.Resize(1);
  t.surfels.p0.col(0) = Eigen::Vector3d(0, 0, 0.1);
  t.surfels.SetFrame(0, Eigen::Matrix3d::Identity());
  t.surfels.radius(0) = 0.001;
  return t;
}

TEST(TruthCompare, HullMeasureSeesACalibrationError) {
  const SmallTruth t = MakeSmallTruth();
  SimWorld* world = t.world.get();
  const CalibratedRig& truth = t.truth;
  const std::vector<cv::Mat>& masks = t.masks;
  const SurfelSet& surfels = t.surfels;
  const HullTruthComparison exact =
      CompareHullWithTruth(*world, truth, masks, surfels, Rigid3d(), 8);
  EXPECT_GT(exact.points, 10000);
  EXPECT_EQ(exact.outside, 0);

  CalibratedRig shifted = truth;
  for (Rigid3d& t : shifted.cam_from_acq) t.translation.x() += 0.004;
  const HullTruthComparison off =
      CompareHullWithTruth(*world, shifted, masks, surfels, Rigid3d(), 8);
  EXPECT_GT(off.Fraction(), 0.01);
  EXPECT_GT(off.outside_max_m, 0.002);
  EXPECT_LT(off.outside_max_m, 0.006);

  // In batches of about 1000 points, the masks asked for once per batch in view order: the same
  // figures to the bit.
  std::vector<int> asked;
  const HullTruthComparison batched = CompareHullWithTruth(
      *world, shifted,
      [&](int v) {
        asked.push_back(v);
        return masks[size_t(v)];
      },
      surfels, Rigid3d(), 8, 1000);
  const size_t views = masks.size();
  ASSERT_GT(asked.size(), 4 * views);
  ASSERT_EQ(asked.size() % views, 0u);
  for (size_t a = 0; a < asked.size(); ++a) EXPECT_EQ(asked[a], int(a % views));
  EXPECT_EQ(batched.points, off.points);
  EXPECT_EQ(batched.outside, off.outside);
  EXPECT_EQ(batched.outside_p99_m, off.outside_p99_m);
  EXPECT_EQ(batched.outside_max_m, off.outside_max_m);
  EXPECT_EQ(batched.reach_m, off.reach_m);
  EXPECT_EQ(batched.surfel_mean_m, off.surfel_mean_m);
  EXPECT_EQ(batched.surfels_far, off.surfels_far);
}

// `srf sim compare`'s library side on a scan folder holding the true calibration, the true
// silhouettes and one surfel: report/truth.json's figures are those of the in-memory comparison;
// a scan without a rig file, a real rig, and a scan not yet calibrated are clear errors.
TEST(TruthCompare, ScanFolderAgainstTheTruth) {
  const SmallTruth t = MakeSmallTruth();
  const fs::path scan = fs::temp_directory_path() / fmt::format("srf_scan_truth_{}", ::getpid());
  fs::remove_all(scan);
  fs::create_directories(scan);
  auto error_of = [&] {
    try {
      CompareScanWithTruth(scan, 8);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(error_of().find(layout::kRig), std::string::npos) << error_of();
  YAML::Node real = YAML::Load(t.rig_text);
  real.remove("sim");
  WriteFileAtomic(scan / layout::kRig, YAML::Dump(real));
  EXPECT_NE(error_of().find("a simulated rig"), std::string::npos) << error_of();
  WriteFileAtomic(scan / layout::kRig, t.rig_text);
  EXPECT_NE(error_of().find(layout::kCalibratedRig), std::string::npos) << error_of();

  WriteFileAtomic(scan / layout::kCalibratedRig, CalibratedRigToJson(t.truth));
  const ScanTruth calibrated = CompareScanWithTruth(scan, 8);
  EXPECT_LT(calibrated.calibration.rotation_deg, 1e-6);
  EXPECT_LT(calibrated.calibration.centre_m, 1e-9);
  EXPECT_FALSE(calibrated.hull.has_value());
  EXPECT_FALSE(ScanTruthToJson(calibrated).contains("hull"));

  for (int v = 0; v < t.truth.NumViews(); ++v) {
    const fs::path p =
        scan / layout::Mask(t.truth.cameras[t.truth.CameraOfView(v)].id, t.truth.StepOfView(v));
    fs::create_directories(p.parent_path());
    ASSERT_TRUE(cv::imwrite(p.string(), t.masks[size_t(v)]));
  }
  WriteSurfelsPly(scan / layout::kSurfels, t.surfels);
  const ScanTruth full = CompareScanWithTruth(scan, 8);
  ASSERT_TRUE(full.hull.has_value());
  const HullTruthComparison direct =
      CompareHullWithTruth(*t.world, t.truth, t.masks, t.surfels, Rigid3d(), 8);
  EXPECT_EQ(full.hull->points, direct.points);
  EXPECT_EQ(full.hull->outside, 0);
  const nlohmann::json j = ScanTruthToJson(full);
  EXPECT_EQ(j["hull"]["true_points"].get<int64_t>(), direct.points);
  EXPECT_EQ(j["hull"]["surfels"].get<int64_t>(), 1);
  EXPECT_DOUBLE_EQ(j["calibration"]["camera_rotation_error_deg"].get<double>(),
                   full.calibration.rotation_deg);
  fs::remove_all(scan);
}

}  // namespace
}  // namespace srf::sim
