#include "sim/truth_compare.h"

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <opencv2/imgproc.hpp>

#include "sim/truth_scan.h"

namespace srf::sim {
namespace {

// A small rig's true silhouettes and calibration: nothing of the object lies outside its hull;
// cameras moved sideways by 4 mm put part of it outside, by about what the shift projects to.
TEST(TruthCompare, HullMeasureSeesACalibrationError) {
  YAML::Node root = YAML::LoadFile(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml");
  root["turntable"]["steps"] = 4;
  root["lamp_arm"]["positions"] = 1;
  auto world = SimWorld::FromRig(ParseRig(YAML::Load(YAML::Dump(root)), "small.yaml"));
  const CalibratedRig truth = TrueCalibration(*world);
  std::vector<cv::Mat> masks;
  for (int v = 0; v < truth.NumViews(); ++v) {
    Image alpha;
    world->RenderView(truth.CameraOfView(v), truth.StepOfView(v), -1, false, &alpha);
    cv::Mat m(alpha.height, alpha.width, CV_8UC1);
    for (int i = 0; i < alpha.width * alpha.height; ++i)
      m.data[i] = alpha.data[size_t(i) * alpha.channels] > 0.5f ? 255 : 0;
    masks.push_back(m);
  }
  SurfelSet surfels;
  surfels.Resize(1);
  surfels.p0.col(0) = Eigen::Vector3d(0, 0, 0.1);
  surfels.SetFrame(0, Eigen::Matrix3d::Identity());
  surfels.radius(0) = 0.001;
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
}

}  // namespace
}  // namespace srf::sim
