#pragma once
// The Pololu Tic stepper driver behind StepperAxis, over any
// UsbControlTransport: libusb for a real Tic (hw/usb_libusb.h), the simulated Tic in tests.
//
// Units: axis degrees in the interface; the Tic counts microsteps, speed in microsteps per
// 10000 s and acceleration in microsteps per second per 100 s. With k = AxisConfig::
// StepsPerDegree() and d = direction:
//   steps = round(d * k * deg),  speed = round(k * deg_s * 10000),  accel = round(k * deg_s2 * 100)
//
// Opening reads the Tic's variables and settings and refuses a Tic that cannot do what the rig
// file says: a control mode other than Serial / I2C / USB, a command timeout the keep-alive cannot
// beat, a step mode other than the axis's microsteps (unless set_step_mode asks the driver to set
// it, with the Tic's "set step mode" command, which lasts until the Tic resets). The rig's
// soft_error_response, when given, is written to the Tic's settings (what it does by itself when
// commands stop coming: a killed process). Then it energizes and leaves safe start.
//
// While the axis is energized a keep-alive thread sends "reset command timeout" every
// keepalive_period_s, because the Tic stops the motor by itself when no command came for its
// command timeout (1000 ms as shipped); so moves continue while the caller does other work.
// Every transfer, the keep-alive's included, is serialised by one mutex and tried again
// transfer_retries times when it fails; when it still fails, the device is looked for again (the
// same serial number, UsbControlTransport::Reopen) for up to reconnect_timeout_s, and the checks
// of the opening are made again before the next move. So one lost transfer, or a replug, does not
// end a capture, and the capture's "energize again and repeat the move" can succeed; a Tic that
// stays away fails the axis with the last error.
//
// The axis is de-energized by Deenergize(), by its destructor, and by SIGINT/SIGTERM
// (hw/safe_stop.h), and refuses to energize or move once the process is stopping on a signal.
// Time goes through the Clock, so the same code runs on the wall clock and on a faster
// simulated one.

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
  // A failed transfer is tried again this many times at once, then the device is looked for
  // again for up to reconnect_timeout_s (clock seconds) before the axis fails.
  int transfer_retries = 2;
  double reconnect_timeout_s = 5.0;
  // Homing direction: false = reverse (towards negative steps), as most rigs mount the switch.
  bool home_forward = false;
};

// Opens the Tic behind `transport` as axis `id`: reads its variables (a dead transport fails
// here), energizes and exits safe start. Throws DeviceError naming the axis.
std::unique_ptr<StepperAxis> OpenTicAxis(const std::string& id, const AxisConfig& config,
                                         std::unique_ptr<UsbControlTransport> transport,
                                         std::shared_ptr<Clock> clock, TicOptions options = {});

}  // namespace srf::hw
