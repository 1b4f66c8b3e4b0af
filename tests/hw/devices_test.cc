// The device registry and `hw check` on the sim-small rig: simulated Tics and GPIO chip plug in
// under "sim"; cameras with no registered back end become failed rows, not a crash.

#include "hw/devices.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "hw/hw_check.h"
#include "sim/devices/register.h"
#include "sim/devices/scaled_clock.h"

namespace srf::hw {
namespace {

TEST(DeviceRegistry, UnregisteredBackendIsAClearError) {
  DeviceRegistry reg;
  CameraConfig c;
  c.id = "cam4";
  c.backend = "sim";
  try {
    reg.OpenCamera(c);
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_STREQ(e.what(), "device camera cam4: no back end registered for \"sim\" cameras");
  }
}

TEST(HwCheck, SimSmallRigRunsAndReportsEveryDevice) {
  const Rig rig = LoadRig(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml");
  auto clock = sim::ScaledClock(10);
  auto world = std::make_shared<sim::WorldState>(int(rig.lamps.size()));
  DeviceRegistry reg = RealBackends();
  sim::RegisterSimDevices(&reg, rig, world, clock);
  CheckOptions o;
  o.blink_s = 0.05;
  const auto rows = CheckRig(rig, reg, o, clock);
  int cams = 0, passed = 0;
  for (const auto& r : rows) {
    if (r.device.rfind("cam", 0) == 0) {
      ++cams;
      EXPECT_FALSE(r.pass);
      EXPECT_NE(r.detail.find("no back end registered for \"sim\" cameras"), std::string::npos)
          << r.detail;
    } else {
      EXPECT_TRUE(r.pass) << r.device << " " << r.check << ": " << r.detail;
      passed += r.pass;
    }
  }
  EXPECT_EQ(cams, 6);
  EXPECT_EQ(passed, 2 + 2 + 4 + 1);  // two axes x (open, move), four lamps, the backlight
  // Everything is back where it started and dark.
  const auto s = world->Snapshot();
  EXPECT_NEAR(s.table_deg, 0, 0.01);
  EXPECT_NEAR(s.arm_deg, 0, 0.02);
  for (bool on : s.lamps_on) EXPECT_FALSE(on);
  EXPECT_FALSE(s.backlight_on);
}

// A camera back end registered later (as the simulator's will be) is used for its name.
TEST(HwCheck, ARegisteredCameraBackendIsUsed) {
  const Rig rig = LoadRig(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml");
  DeviceRegistry reg;
  int opened = 0;
  reg.RegisterCamera("sim", [&](const CameraConfig& c) -> std::unique_ptr<Camera> {
    ++opened;
    throw DeviceError("camera " + c.id, "test back end");
  });
  EXPECT_THROW(reg.OpenCamera(rig.cameras[0]), DeviceError);
  EXPECT_EQ(opened, 1);
}

}  // namespace
}  // namespace srf::hw
