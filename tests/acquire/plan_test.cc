#include "acquire/plan.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/options.h"

namespace srf::acquire {
namespace {

TEST(Plan, ReferenceRigMatchesMatusiksFigures) {
  // 6 cameras x 72 steps x 60 lamps x 4 exposures = 103,680 exposures of 1360x1032 (DESIGN 5.3).
  Rig rig = LoadRig(fs::path(SRF_SOURCE_DIR) / "configs/rigs/sim-doll.yaml");
  for (auto& c : rig.cameras) c.pixel_format = "RGB8";
  CaptureOptions o;
  o.targets = false;
  o.backgrounds = false;
  const CapturePlan p = PlanCapture(rig, o);
  EXPECT_EQ(p.Count(UnitKind::kObject), 72 * 60);
  EXPECT_EQ(p.exposures, 103680);
  // 407 GiB of 8-bit RGB frames.
  EXPECT_NEAR(double(p.raw_bytes) / double(1ull << 30), 407.0, 1.0);
}

TEST(Plan, OrderAndTargets) {
  const Rig rig = LoadRig(fs::path(SRF_SOURCE_DIR) / "configs/rigs/sim-small.yaml");
  const CapturePlan p = PlanCapture(rig, CaptureOptions{});
  EXPECT_EQ(p.Count(UnitKind::kBackground), 12);
  EXPECT_EQ(p.Count(UnitKind::kBacklight), 12);
  EXPECT_EQ(p.Count(UnitKind::kTarget), 12);
  EXPECT_EQ(p.Count(UnitKind::kMirrorSphere), 24);
  EXPECT_EQ(p.Count(UnitKind::kObject), 12 * 24);
  // Backgrounds first, the object last, the object in step -> arm -> lamp order.
  EXPECT_EQ(p.units.front().kind, UnitKind::kBackground);
  EXPECT_EQ(p.units.back().kind, UnitKind::kObject);
  const auto first_obj = std::find_if(p.units.begin(), p.units.end(), [](const CaptureUnit& u) {
    return u.kind == UnitKind::kObject;
  });
  EXPECT_EQ(first_obj[1].lamp, 1);
  EXPECT_EQ(first_obj[4].arm_position, 1);
  EXPECT_EQ(first_obj[24].step, 1);
  CaptureOptions no;
  no.targets = false;
  EXPECT_EQ(PlanCapture(rig, no).Count(UnitKind::kTarget), 0);
  // Against the backlight: one unit per table step, before that step's lamps.
  CaptureOptions backlit;
  backlit.backlit_silhouettes = true;
  const CapturePlan b = PlanCapture(rig, backlit);
  EXPECT_EQ(b.Count(UnitKind::kObjectBacklit), 12);
  EXPECT_EQ(b.Count(UnitKind::kObject), 12 * 24);
  const auto first_backlit = std::find_if(b.units.begin(), b.units.end(), [](const CaptureUnit& u) {
    return u.kind == UnitKind::kObjectBacklit;
  });
  EXPECT_EQ(first_backlit[1].kind, UnitKind::kObject);
  EXPECT_EQ(first_backlit[1].step, first_backlit->step);
  EXPECT_EQ(first_backlit[25].kind, UnitKind::kObjectBacklit);
  Rig dark = rig;
  dark.backlight.reset();
  EXPECT_THROW(PlanCapture(dark, backlit), InputError);
  // Journals and records from before the option lack it (made at its default); no other key
  // may be missing.
  EXPECT_TRUE(IsCaptureOptionAddedLater("backlit_silhouettes"));
  EXPECT_FALSE(IsCaptureOptionAddedLater("bracket"));
  EXPECT_FALSE(CaptureOptions{}.backlit_silhouettes);
}

TEST(Plan, TrapezoidMoveTime) {
  AxisConfig a;
  a.speed_deg_s = 20;
  a.accel_deg_s2 = 40;
  EXPECT_DOUBLE_EQ(MoveSeconds(a, 30), 30.0 / 20 + 20.0 / 40);   // reaches full speed
  EXPECT_DOUBLE_EQ(MoveSeconds(a, 5), 2 * std::sqrt(5.0 / 40));  // triangle profile
  EXPECT_DOUBLE_EQ(MoveSeconds(a, -30), MoveSeconds(a, 30));
}

TEST(Plan, OptionsChecked) {
  CaptureOptions o;
  EXPECT_EQ(o.Check(), "");
  o.exposures_us = "1000,500";
  EXPECT_NE(o.Check().find("increasing"), std::string::npos);
  o.exposures_us = "1000,abc";
  EXPECT_NE(o.Check().find("abc"), std::string::npos);
  o.exposures_us = "1000";
  try {
    ParseFlagValue("bracket", "auto", &o.bracket);
    FAIL() << "expected an error for bracket \"auto\"";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bracket"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace srf::acquire
