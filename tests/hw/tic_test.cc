// The Tic driver (hw/tic.cc) against the simulated Tic (sim/devices/sim_tic.cc), on a clock
// running 10x faster than the wall clock (sim/devices/scaled_clock.h). Expected bytes are
// written out from DESIGN.md 5.1 / Pololu's protocol, not taken from hw/tic_protocol.h.

#include "hw/tic.h"

#include <cmath>
#include <cstdio>
#include <functional>

#include <gtest/gtest.h>

#include "core/error.h"
#include "sim/devices/scaled_clock.h"
#include "sim/devices/sim_tic.h"

namespace srf::hw {
namespace {

constexpr double kSpeedup = 10;

// The sim-small turntable: 3200 steps/rev x 18 = 160 microsteps per degree.
AxisConfig Turntable() {
  AxisConfig c;
  c.backend = "sim";
  c.steps_per_rev = 3200;
  c.gear_ratio = 18;
  c.speed_deg_s = 20;
  c.accel_deg_s2 = 40;
  c.tolerance_deg = 0.01;
  return c;
}

// Time of a trapezoid (or triangle) move of d with top speed v and acceleration a.
double KinematicTime(double d, double v, double a) {
  return d >= v * v / a ? d / v + v / a : 2 * std::sqrt(d / a);
}

struct Rig {
  std::shared_ptr<Clock> clock;
  std::shared_ptr<sim::WorldState> world = std::make_shared<sim::WorldState>(4);
  std::shared_ptr<sim::SimTic> tic;
  std::unique_ptr<StepperAxis> axis;

  explicit Rig(AxisConfig config = Turntable(), TicOptions options = {},
               sim::SimTicOptions sim_options = {}, double speedup = kSpeedup)
      : clock(sim::ScaledClock(speedup)) {
    sim_options.world_axis = sim::WorldAxis::kTable;
    sim_options.steps_per_degree = config.StepsPerDegree();
    sim_options.direction = config.direction;
    tic = std::make_shared<sim::SimTic>(clock, sim_options, world);
    axis = OpenTicAxis("turntable", config, tic->Connect(), clock, options);
  }
  // Recorded writes (bmRequestType 0x40), reads and keep-alives left out.
  std::vector<sim::RecordedTransfer> Commands() const {
    std::vector<sim::RecordedTransfer> out;
    for (const auto& t : tic->Transfers())
      if (t.request_type == 0x40 && t.request != 0x8C) out.push_back(t);
    return out;
  }
};

std::string What(const std::function<void()>& f) {
  try {
    f();
  } catch (const DeviceError& e) {
    return e.what();
  }
  return "no error";
}

TEST(TicDriver, OpenReadsThenEnergizesAndExitsSafeStart) {
  Rig r;
  const auto t = r.tic->Transfers();
  ASSERT_GE(t.size(), 4u);
  // Get variables: 0xC0, request 0xA1, wValue 0, wIndex = offset 0, the block's length.
  EXPECT_EQ(t[0].request_type, 0xC0);
  EXPECT_EQ(t[0].request, 0xA1);
  EXPECT_EQ(t[0].value, 0);
  EXPECT_EQ(t[0].index, 0);
  EXPECT_GE(t[0].length, 0x2A);
  EXPECT_EQ(t[1].request_type, 0x40);
  EXPECT_EQ(t[1].request, 0x85);  // energize
  EXPECT_EQ(t[1].length, 0);
  EXPECT_EQ(t[2].request_type, 0x40);
  EXPECT_EQ(t[2].request, 0x83);  // exit safe start
  EXPECT_EQ(t[3].request, 0xA1);
  EXPECT_TRUE(r.tic->Energized());
  EXPECT_EQ(r.tic->Errors(), 0);
  const AxisState s = r.axis->State();
  EXPECT_TRUE(s.energized);
  EXPECT_TRUE(s.position_uncertain);  // never homed
  EXPECT_EQ(s.error_text, "");
}

TEST(TicDriver, MoveEncodesTargetSpeedAndAccelerationByteForByte) {
  Rig r;
  r.tic->ClearTransfers();
  r.axis->MoveTo(-30, 20, 40);
  const auto c = r.Commands();
  ASSERT_EQ(c.size(), 5u);
  EXPECT_EQ(c[0].request, 0x83);  // exit safe start
  // Max speed: 20 deg/s x 160 = 3200 steps/s = 32,000,000 per 10000 s = 0x01E84800.
  EXPECT_EQ(c[1].request, 0xE6);
  EXPECT_EQ(c[1].value, 0x4800);
  EXPECT_EQ(c[1].index, 0x01E8);
  // Max accel and decel: 40 deg/s^2 x 160 = 6400 steps/s^2 = 640,000 per 100 s = 0x0009C400.
  EXPECT_EQ(c[2].request, 0xEA);
  EXPECT_EQ(c[2].value, 0xC400);
  EXPECT_EQ(c[2].index, 0x0009);
  EXPECT_EQ(c[3].request, 0xE9);
  EXPECT_EQ(c[3].value, 0xC400);
  EXPECT_EQ(c[3].index, 0x0009);
  // Target: -30 deg x 160 = -4800 = 0xFFFFED40 (two's complement).
  EXPECT_EQ(c[4].request, 0xE0);
  EXPECT_EQ(c[4].value, 0xED40);
  EXPECT_EQ(c[4].index, 0xFFFF);
  for (const auto& t : c) {
    EXPECT_EQ(t.request_type, 0x40);
    EXPECT_EQ(t.length, 0);
  }
}

// The simulated Tic's own arrival time (its motion is a function of clock time, not of polling)
// against the trapezoid formula; the driver sees the arrival at its next poll.
TEST(TicDriver, MoveArrivesInTheKinematicTime) {
  for (double deg : {30.0, 1.0}) {
    Rig r;
    r.tic->ClearTransfers();
    const double t0 = r.clock->Now();
    r.axis->MoveTo(deg, 20, 40);
    r.axis->WaitUntilThere(0.01, 30);
    const double seen = r.clock->Now() - t0;
    double commanded = -1;
    for (const auto& t : r.tic->Transfers())
      if (t.request == 0xE0) commanded = t.t;
    ASSERT_GE(commanded, 0);
    const double took = r.tic->ArrivedAt() - commanded;
    // 30 deg: 0.5 s accelerating, 1 s cruising at 20 deg/s, 0.5 s braking: d/v + v/a = 2.0 s.
    // 1 deg: a triangle, 2 sqrt(d/a) = 0.316 s.
    const double expected = KinematicTime(deg, 20, 40);
    std::printf("move %.0f deg: simulated Tic %.3f s, driver saw %.3f s, kinematic %.3f s\n", deg,
                took, seen, expected);
    EXPECT_NEAR(took, expected, 0.01 * expected + 0.005) << deg << " deg";
    EXPECT_GE(seen, took - 0.005);
    EXPECT_LT(seen, took + 0.5);  // one poll period, stretched by scheduling on a busy machine
    EXPECT_NEAR(r.axis->State().position_deg, deg, 0.01);
    EXPECT_NEAR(r.world->Snapshot().table_deg, deg, 0.01);
    EXPECT_EQ(r.tic->Errors(), 0);
  }
}

// At 4x (not 10x) so that a busy machine's scheduling delays stay far inside the 0.5 s margin
// between the keep-alive period and the Tic's timeout.
TEST(TicDriver, KeepAliveEveryHalfSecondCarriesAMoveLongerThanTheTimeout) {
  Rig r(Turntable(), {}, {}, /*speedup=*/4);
  r.axis->MoveTo(60, 20, 40);  // 3.5 s, over three times the Tic's 1 s command timeout
  r.axis->WaitUntilThere(0.01, 30);
  EXPECT_EQ(r.tic->Errors(), 0);
  std::vector<double> keepalive;
  for (const auto& t : r.tic->Transfers())
    if (t.request_type == 0x40 && t.request == 0x8C) {
      EXPECT_EQ(t.value, 0);
      EXPECT_EQ(t.index, 0);
      keepalive.push_back(t.t);
    }
  ASSERT_GE(keepalive.size(), 6u);
  for (size_t i = 1; i < keepalive.size(); ++i)
    EXPECT_NEAR(keepalive[i] - keepalive[i - 1], 0.5, 0.25) << "gap " << i;
}

TEST(TicDriver, WithoutKeepAliveTheTicStopsWithTheTimeoutBit) {
  TicOptions o;
  o.keepalive_period_s = 0;
  Rig r(Turntable(), o);
  const double t0 = r.clock->Now();
  r.axis->MoveTo(60, 20, 40);
  const std::string msg = What([&] { r.axis->WaitUntilThere(0.01, 30); });
  EXPECT_NE(msg.find("command timeout"), std::string::npos) << msg;
  EXPECT_NE(msg.find("turntable"), std::string::npos) << msg;
  // The timeout falls 1 s after the last command: 0.5 s accelerating (5 deg) and 0.5 s cruising
  // at 20 deg/s (10 deg) put the table at 15 deg; stopping at 40 deg/s^2 adds v^2 / 2a = 5 deg,
  // so it stops near 20 deg, far short of 60.
  r.clock->SleepFor(1.0);
  const double stopped_deg = r.tic->PositionSteps() / 160.0;
  EXPECT_NEAR(stopped_deg, 20, 1.0);
  std::printf("no keep-alive: stopped at %.3f deg (expected 20)\n", stopped_deg);
  EXPECT_EQ(r.tic->VelocityStepsS(), 0);
  EXPECT_TRUE(r.tic->Errors() & 0x40);  // command timeout
  EXPECT_TRUE(r.tic->Errors() & 0x80);  // safe start re-armed
  EXPECT_LT(r.clock->Now() - t0, 5);
  // A new move exits safe start again and arrives (keep-alive is still off, so keep it short).
  r.axis->MoveTo(stopped_deg + 1, 20, 40);
  r.axis->WaitUntilThere(0.01, 5);
}

TEST(TicDriver, StallIsReported) {
  Rig r;
  r.axis->MoveTo(30, 20, 40);
  r.clock->SleepFor(0.5);
  r.tic->InjectStall();
  const std::string msg = What([&] { r.axis->WaitUntilThere(0.01, 30); });
  EXPECT_NE(msg.find("turntable"), std::string::npos) << msg;
  EXPECT_NE(msg.find("motor driver error"), std::string::npos) << msg;
  EXPECT_LT(r.axis->State().position_deg, 30);
}

TEST(TicDriver, DisconnectIsReported) {
  Rig r;
  r.axis->MoveTo(30, 20, 40);
  r.clock->SleepFor(0.3);
  r.tic->Disconnect();
  const std::string msg = What([&] { r.axis->WaitUntilThere(0.01, 30); });
  EXPECT_NE(msg.find("turntable"), std::string::npos) << msg;
  EXPECT_NE(msg.find("disconnected"), std::string::npos) << msg;
  EXPECT_NE(What([&] { r.axis->State(); }).find("disconnected"), std::string::npos);
}

TEST(TicDriver, DirectionAndGearingMapDegreesToSteps) {
  AxisConfig c = Turntable();
  c.direction = -1;
  c.gear_ratio = 10;  // 3200 x 10 / 360 = 88.89 steps per degree
  Rig r(c);
  r.axis->MoveTo(9, 30, 60);
  r.axis->WaitUntilThere(0.02, 30);
  EXPECT_NEAR(r.tic->PositionSteps(), -800, 0.5);
  EXPECT_NEAR(r.axis->State().position_deg, 9, 0.02);
  EXPECT_NEAR(r.world->Snapshot().table_deg, 9, 0.02);
}

TEST(TicDriver, HomesToTheSwitch) {
  AxisConfig c = Turntable();
  c.home_switch = true;
  sim::SimTicOptions so;
  so.home_switch_steps = -800;  // 5 deg below the power-up position
  Rig r(c, {}, so);
  r.tic->ClearTransfers();
  r.axis->Home(30);
  const auto cmds = r.Commands();
  ASSERT_GE(cmds.size(), 2u);
  EXPECT_EQ(cmds[1].request, 0x97);  // go home
  EXPECT_EQ(cmds[1].value, 0);       // reverse
  const AxisState s = r.axis->State();
  EXPECT_FALSE(s.position_uncertain);
  EXPECT_FALSE(s.homing);
  EXPECT_NEAR(s.position_deg, 0, 1e-9);
  // Without a switch in the rig, Home refuses.
  Rig plain;
  EXPECT_NE(What([&] { plain.axis->Home(1); }).find("no home switch"), std::string::npos);
}

TEST(TicDriver, DeenergizeIsReportedInState) {
  Rig r;
  r.axis->Deenergize();
  const AxisState s = r.axis->State();
  EXPECT_FALSE(s.energized);
  EXPECT_EQ(s.error_text, "intentionally de-energized");
}

TEST(SimTic, RejectsMalformedTransfers) {
  auto clock = sim::ScaledClock(kSpeedup);
  auto tic = std::make_shared<sim::SimTic>(clock, sim::SimTicOptions{});
  uint8_t buf[256];
  EXPECT_THROW(tic->ControlTransfer(0xC0, 0xA1, 0, 0x50, buf, 0x40, 100), DeviceError);
  EXPECT_THROW(tic->ControlTransfer(0x40, 0x42, 0, 0, nullptr, 0, 100), DeviceError);
  EXPECT_THROW(tic->ControlTransfer(0x21, 0xA1, 0, 0, buf, 4, 100), DeviceError);
  EXPECT_EQ(tic->ControlTransfer(0xC0, 0xA1, 0, 0x22, buf, 4, 100), 4);
}

}  // namespace
}  // namespace srf::hw
