#include "core/calibrated_rig.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/rig.h"

namespace srf {
namespace {

CalibratedRig SmallRig() {
  return CalibratedRig::FromRig(LoadRig(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml"));
}

TEST(CalibratedRig, FromRigMatchesTheRigsNominalViewsAndLamps) {
  const Rig rig = LoadRig(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml");
  const CalibratedRig c = CalibratedRig::FromRig(rig);
  EXPECT_EQ(c.Check(), "");
  EXPECT_EQ(c.NumViews(), rig.NumViews());
  EXPECT_EQ(c.NumLampDirections(), rig.NumLampDirections());
  for (int s = 0; s < rig.turntable.steps; ++s)
    for (int k = 0; k < int(rig.cameras.size()); ++k) {
      const int v = c.ViewIndex(k, s);
      EXPECT_EQ(c.CameraOfView(v), k);
      EXPECT_EQ(c.StepOfView(v), s);
      EXPECT_LT((c.cam_from_acq[v].Matrix3x4() - rig.CamFromAcq(k, s).Matrix3x4()).norm(), 1e-12);
    }
  const Eigen::Vector3d l = rig.LampPositionInAcq(1, 2, 3);
  EXPECT_LT((c.LampDirection(3, 2 * int(rig.lamps.size()) + 1) - l.normalized()).norm(), 1e-12);
}

TEST(CalibratedRig, JsonRoundTripIsExact) {
  CalibratedRig c = SmallRig();
  c.cameras[0].intrinsics.params[4] = -0.123456789012345;
  const CalibratedRig back = CalibratedRigFromJson(CalibratedRigToJson(c), "rig.json");
  ASSERT_EQ(back.NumViews(), c.NumViews());
  EXPECT_EQ(back.cameras[0].intrinsics.params, c.cameras[0].intrinsics.params);
  for (int v = 0; v < c.NumViews(); ++v) {
    EXPECT_EQ(back.cam_from_acq[v].translation, c.cam_from_acq[v].translation);
    EXPECT_EQ(back.cam_from_acq[v].rotation.coeffs(), c.cam_from_acq[v].rotation.coeffs());
  }
  EXPECT_EQ(back.lamp_in_acq, c.lamp_in_acq);
  EXPECT_EQ(back.table_deg, c.table_deg);
}

TEST(CalibratedRig, RejectsBadFilesNamingTheField) {
  const std::string good = CalibratedRigToJson(SmallRig());
  auto message = [](const std::string& text) {
    try {
      CalibratedRigFromJson(text, "calib/rig.json");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(message("{").find("expected JSON"), std::string::npos);
  // Found by the json fuzzer: a number too large for a double is a parse error too.
  EXPECT_NE(message(R"({"steps": 3.14e6488})").find("expected JSON"), std::string::npos);
  EXPECT_NE(message(R"({"format": "other"})").find("format"), std::string::npos);
  EXPECT_NE(message(R"({"format": 5})").find("format"), std::string::npos);  // json fuzzer
  EXPECT_NE(message("[1, 2]").find("format"), std::string::npos);
  std::string bad = good;
  bad.replace(bad.find("\"steps\": 12"), 11, "\"steps\": 13");
  EXPECT_NE(message(bad).find("table_deg"), std::string::npos);
  bad = good;
  bad.replace(bad.find("\"format_version\": 1"), 19, "\"format_version\": 9");
  EXPECT_NE(message(bad).find("newer"), std::string::npos);
  bad = good;
  bad.replace(bad.find("\"lamp_model\": \"near\""), 20, "\"lamp_model\": \"far\"");
  EXPECT_NE(message(bad).find("lamp_model"), std::string::npos);
  EXPECT_THROW(LoadCalibratedRig("/nonexistent/calib/rig.json"), InputError);
  try {
    LoadCalibratedRig("/nonexistent/calib/rig.json");
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("srf calibrate"), std::string::npos);
  }
}

}  // namespace
}  // namespace srf
