#pragma once
// The Pololu Tic stepper driver (DESIGN.md 5.1) behind StepperAxis, over any
// UsbControlTransport: libusb for a real Tic (hw/usb_libusb.h), the simulated Tic in tests.
//
// Units: axis degrees in the interface; the Tic counts microsteps, speed in microsteps per
// 10000 s and acceleration in microsteps per second per 100 s. With k = AxisConfig::
// StepsPerDegree() and d = direction:
//   steps = round(d * k * deg),  speed = round(k * deg_s * 10000),  accel = round(k * deg_s2 * 100)
//
// Opening energizes the motor and leaves safe start. While the axis is energized a keep-alive
// thread sends "reset command timeout" every keepalive_period_s, because the Tic stops the motor
// by itself 1000 ms after the last command; so moves continue while the caller does other work.
// All transfers, the keep-alive's included, are serialised by one mutex. Time goes through the
// Clock, so the same code runs on the wall clock and on a faster simulated one.

#include <memory>
#include <string>

#include "core/rig.h"
#include "hw/clock.h"
#include "hw/stepper.h"
#include "hw/usb.h"

namespace srf::hw {

struct TicOptions {
  // Period of the keep-alive command; must stay well under the Tic's 1 s timeout. 0 turns the
  // keep-alive off (only to test what happens without it).
  double keepalive_period_s = 0.5;
  // How often WaitUntilThere and Home read the Tic's variables.
  double poll_period_s = 0.02;
  // A move whose position has not changed for this long while away from its target is a stall.
  double stall_timeout_s = 1.0;
  int transfer_timeout_ms = 500;
  // Homing direction: false = reverse (towards negative steps), as most rigs mount the switch.
  bool home_forward = false;
};

// Opens the Tic behind `transport` as axis `id`: reads its variables (a dead transport fails
// here), energizes and exits safe start. Throws DeviceError naming the axis.
std::unique_ptr<StepperAxis> OpenTicAxis(const std::string& id, const AxisConfig& config,
                                         std::unique_ptr<UsbControlTransport> transport,
                                         std::shared_ptr<Clock> clock, TicOptions options = {});

}  // namespace srf::hw
