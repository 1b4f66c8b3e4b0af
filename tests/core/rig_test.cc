#include "core/rig.h"

#include <cmath>
#include <regex>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/yaml_map.h"

namespace srf {
namespace {

const std::string kRig = R"(rig:
  name: t
  backend: sim
cameras:
  - id: cam0
    width: 64
    height: 48
    intrinsics: {fx: 100}
    cam_from_rig: {eye_m: [1, 0, 0.2], look_at: [0, 0, 0.1]}
turntable:
  steps: 4
lamps:
  - id: l0
    line: {chip: c, offset: 0}
    elevation_deg: 30
    distance_m: 1.5
)";

std::string ErrorOf(const std::string& yaml) {
  try {
    ParseRig(YamlMap::LoadString(yaml, "rig.yaml"), "rig.yaml");
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

TEST(Rig, LoadsReferenceRigs) {
  const Rig small = LoadRig(fs::path(SRF_SOURCE_DIR) / "configs/rigs/sim-small.yaml");
  EXPECT_EQ(small.NumViews(), 72);
  EXPECT_EQ(small.NumLampDirections(), 24);
  EXPECT_EQ(small.cameras[0].intrinsics.width, 256);
  EXPECT_TRUE(small.target.has_value());
  EXPECT_TRUE(small.sim.IsMap());
  const Rig doll = LoadRig(fs::path(SRF_SOURCE_DIR) / "configs/rigs/sim-doll.yaml");
  EXPECT_EQ(doll.NumViews(), 432);
  EXPECT_EQ(doll.NumLampDirections(), 60);
}

TEST(Rig, MinimalRigAndGeometry) {
  const Rig r = ParseRig(YAML::Load(kRig), "rig.yaml");
  EXPECT_EQ(r.cameras[0].backend, "sim");
  EXPECT_DOUBLE_EQ(r.cameras[0].intrinsics.cx(), 31.5);
  // No sim: section, so no simulated world and no truth (`srf sim compare` refuses the rig).
  // A default YAML::Node is a defined null; rig.sim once was one for every rig.
  EXPECT_FALSE(r.sim.IsDefined());
  EXPECT_FALSE(Rig().sim.IsDefined());
  // Step 1 of 4 turns the object by 90 degrees: a point on +x of the object appears on +y.
  const Eigen::Vector3d p = r.RigFromAcq(1) * Eigen::Vector3d::UnitX();
  EXPECT_LT((p - Eigen::Vector3d::UnitY()).norm(), 1e-12);
  // The lamp keeps its room position, so in the object's frame it turns the other way.
  const Eigen::Vector3d l0 = r.LampPositionInAcq(0, 0, 0), l1 = r.LampPositionInAcq(0, 0, 1);
  EXPECT_NEAR(l0.norm(), 1.5, 1e-12);
  EXPECT_NEAR(
      l0.dot(l1) / (1.5 * 1.5),
      std::cos(M_PI / 2) * std::pow(std::cos(M_PI / 6), 2) + std::pow(std::sin(M_PI / 6), 2),
      1e-12);
}

// The axis's microstepping (issue: a factory Tic is in full step; the rig must say which step
// mode its steps_per_rev assumes).
TEST(Rig, MicrosteppingFromStepsPerRevOrGivenAndChecked) {
  auto turntable = [](const std::string& keys) {
    std::string y = kRig;
    y.replace(y.find("  steps: 4"), 10, "  steps: 4\n" + keys);
    return y;
  };
  Rig r = ParseRig(YAML::Load(kRig), "rig.yaml");
  EXPECT_EQ(r.turntable.microsteps, 16);  // 3200 / 200
  EXPECT_FALSE(r.turntable.set_step_mode);
  r = ParseRig(YAML::Load(turntable("  microsteps: 4\n  set_step_mode: true")), "rig.yaml");
  EXPECT_EQ(r.turntable.microsteps, 4);
  EXPECT_DOUBLE_EQ(r.turntable.steps_per_rev, 800);
  EXPECT_TRUE(r.turntable.set_step_mode);
  r = ParseRig(YAML::Load(turntable("  full_steps_per_rev: 400\n  steps_per_rev: 12800")),
               "rig.yaml");
  EXPECT_EQ(r.turntable.microsteps, 32);
  std::string e = ErrorOf(turntable("  steps_per_rev: 3000"));
  EXPECT_NE(e.find("turntable.steps_per_rev"), std::string::npos) << e;
  EXPECT_NE(e.find("give microsteps"), std::string::npos) << e;
  e = ErrorOf(turntable("  microsteps: 12"));
  EXPECT_NE(e.find("turntable.microsteps"), std::string::npos) << e;
  e = ErrorOf(turntable("  microsteps: 8\n  steps_per_rev: 3200"));
  EXPECT_NE(e.find("200 x 8 = 1600, got 3200"), std::string::npos) << e;
  e = ErrorOf(turntable("  soft_error_response: stop"));
  EXPECT_NE(e.find("turntable.soft_error_response"), std::string::npos) << e;
  // 3e-6 deg/s at 3200 x 1 / 360 microsteps per degree is 0.27 per 10000 s: the Tic runs 0.
  e = ErrorOf(turntable("  speed_deg_s: 0.00003"));
  EXPECT_NE(e.find("turntable.speed_deg_s"), std::string::npos) << e;
  EXPECT_NE(e.find("1 to 6 behave as 0"), std::string::npos) << e;
}

TEST(Rig, UnknownKeyNamedWithLine) {
  std::string y = kRig;
  y.replace(y.find("    width: 64"), 13, "    widht: 64\n    width: 64");
  const std::string e = ErrorOf(y);
  EXPECT_NE(e.find("cameras[0].widht"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key"), std::string::npos) << e;
  EXPECT_NE(e.find("rig.yaml:6"), std::string::npos) << e;
}

TEST(Rig, WrongTypeNamed) {
  std::string y = kRig;
  y.replace(y.find("steps: 4"), 8, "steps: four");
  const std::string e = ErrorOf(y);
  EXPECT_NE(e.find("turntable.steps"), std::string::npos) << e;
  EXPECT_NE(e.find("expected a positive integer, got \"four\""), std::string::npos) << e;
}

TEST(Rig, NegativeCountNamed) {
  std::string y = kRig;
  y.replace(y.find("steps: 4"), 8, "steps: -4");
  const std::string e = ErrorOf(y);
  EXPECT_NE(e.find("turntable.steps"), std::string::npos) << e;
  EXPECT_NE(e.find("positive"), std::string::npos) << e;
  std::string y2 = kRig;
  y2.replace(y2.find("height: 48"), 10, "height: -48");
  EXPECT_NE(ErrorOf(y2).find("cameras[0].height"), std::string::npos);
}

TEST(Rig, OtherProblemsNamed) {
  std::string y = kRig;
  y.replace(y.find("offset: 0"), 9, "offset: 2.5");
  EXPECT_NE(ErrorOf(y).find("lamps[0].line.offset"), std::string::npos);
  y = kRig;
  y.replace(y.find("backend: sim"), 12, "backend: magic");
  EXPECT_NE(ErrorOf(y).find("rig.backend"), std::string::npos);
  EXPECT_NE(ErrorOf("cameras: [").find("YAML syntax"), std::string::npos);
  EXPECT_NE(ErrorOf("[1, 2]").find("expected a mapping"), std::string::npos);
  y = kRig;
  y += y.substr(y.find("  - id: l0"));  // the same lamp twice
  EXPECT_NE(ErrorOf(y).find("duplicate"), std::string::npos) << ErrorOf(y);
}

// The camera's hardware trigger: the GPIO line and the camera input it is wired to, with the
// edge (GenICam SFNC TriggerSource, TriggerActivation); defaults Line1 and RisingEdge.
TEST(Rig, CameraTriggerSourceAndActivation) {
  const std::string cam = "    cam_from_rig: {eye_m: [1, 0, 0.2], look_at: [0, 0, 0.1]}\n";
  auto with = [&](const std::string& trigger) {
    std::string y = kRig;
    y.insert(y.find(cam) + cam.size(), "    trigger: " + trigger + "\n");
    return y;
  };
  Rig r = ParseRig(YamlMap::LoadString(with("{chip: c, offset: 3}"), "rig.yaml"), "rig.yaml");
  ASSERT_TRUE(r.cameras[0].trigger.has_value());
  EXPECT_EQ(r.cameras[0].trigger->offset, 3);
  EXPECT_EQ(r.cameras[0].trigger_source, "Line1");
  EXPECT_EQ(r.cameras[0].trigger_activation, "RisingEdge");
  r = ParseRig(
      YamlMap::LoadString(with("{chip: c, offset: 3, source: Line0, activation: FallingEdge}"),
                          "rig.yaml"),
      "rig.yaml");
  EXPECT_EQ(r.cameras[0].trigger_source, "Line0");
  EXPECT_EQ(r.cameras[0].trigger_activation, "FallingEdge");
  // One clear error naming the file, line and field, and what was expected.
  std::string e = ErrorOf(with("{chip: c, offset: 3, source: Software}"));
  EXPECT_NE(e.find("rig.yaml:10"), std::string::npos) << e;
  EXPECT_NE(e.find("cameras[0].trigger.source"), std::string::npos) << e;
  EXPECT_NE(e.find("(Line0, Line1, ...), got \"Software\""), std::string::npos) << e;
  e = ErrorOf(with("{chip: c, offset: 3, activation: AnyEdge}"));
  EXPECT_NE(e.find("cameras[0].trigger.activation"), std::string::npos) << e;
  EXPECT_NE(e.find("expected one of RisingEdge, FallingEdge, got \"AnyEdge\""), std::string::npos)
      << e;
  e = ErrorOf(with("{chip: c, offset: 3, edge: RisingEdge}"));
  EXPECT_NE(e.find("cameras[0].trigger.edge"), std::string::npos) << e;
}

TEST(Rig, MissingFileIsInputError) { EXPECT_THROW(LoadRig("/nonexistent/rig.yaml"), InputError); }

}  // namespace
}  // namespace srf
