#include "sim/truth_scan.h"

#include <unistd.h>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "core/error.h"
#include "core/image.h"
#include "scan/layout.h"
#include "scan/scan_folder.h"

namespace srf::sim {
namespace {

TEST(TruthScan, WritesEveryViewLampAndTheTrueCalibration) {
  YAML::Node root = YAML::LoadFile(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml");
  root["turntable"]["steps"] = 2;
  root["lamp_arm"]["positions"] = 1;
  const std::string text = YAML::Dump(root);
  const Rig rig = ParseRig(YAML::Load(text), "small.yaml");
  auto world = SimWorld::FromRig(rig);
  const fs::path dir =
      fs::temp_directory_path() / fmt::format("srf_truth_scan_test_{}", ::getpid());
  fs::remove_all(dir);
  WriteTruthScan(*world, text, dir);
  const ScanFolder scan = ScanFolder::Open(dir);
  ASSERT_NE(scan.LastRecord("sim-truth"), nullptr);
  const CalibratedRig calib = LoadCalibratedRig(dir / layout::kCalibratedRig);
  ASSERT_EQ(calib.NumViews(), 2 * int(rig.cameras.size()));
  for (int v = 0; v < calib.NumViews(); ++v) {
    const int c = calib.CameraOfView(v), s = calib.StepOfView(v);
    const Rigid3d truth = world->CamFromAcq(c, world->true_rig().turntable.AngleDeg(s));
    EXPECT_LT((calib.cam_from_acq[v].Matrix3x4() - truth.Matrix3x4()).norm(), 1e-12);
  }
  const std::string cam = rig.cameras[1].id;
  const Image hdr = ReadExr(dir / layout::HdrImage(cam, 1, 0, 2));
  const Image truth = world->RenderView(1, 1, 2);
  ASSERT_EQ(hdr.pixels(), truth.pixels());
  double max_rel = 0;
  for (size_t i = 0; i < hdr.data.size(); ++i)
    max_rel = std::max(max_rel, double(std::abs(hdr.data[i] - truth.data[i]) /
                                       std::max(1e-3f, std::abs(truth.data[i]))));
  EXPECT_LT(max_rel, 1e-3);  // half-float rounding
  EXPECT_TRUE(fs::exists(dir / layout::BackgroundImage(cam, 0)));
  EXPECT_TRUE(fs::exists(dir / layout::TruthMask(cam, 1)));
  EXPECT_THROW(WriteTruthScan(*world, text, dir), Error);  // not empty: nothing overwritten
  fs::remove_all(dir);
}

}  // namespace
}  // namespace srf::sim
