#pragma once
// A stepper-driven rotation axis: the turntable or the lamp arm. Back ends: the
// Pololu Tic over a USB control-transfer transport (hw/usb.h), and the simulator's Tic behind the
// same transport. Positions are axis degrees (gearing, steps per revolution and direction from
// the rig file are applied by the driver). Failures throw DeviceError naming the axis.

#include <cstdint>
#include <string>

namespace srf::hw {

struct AxisState {
  double position_deg = 0;
  double target_deg = 0;
  double velocity_deg_s = 0;
  bool energized = false;
  bool homing = false;
  bool position_uncertain = false;
  int microsteps = 0;  // the controller's step mode: microsteps per full step
  // What the controller does by itself when commands stop coming (a killed host), as its
  // settings say: "command timeout 1000 ms, soft error response decel_to_hold".
  std::string on_host_loss;
  uint16_t errors = 0;     // the controller's error bits (Tic: error status variable)
  std::string error_text;  // the errors in words, "" when none
};

class StepperAxis {
 public:
  virtual ~StepperAxis() = default;
  virtual std::string id() const = 0;
  // Energize and leave safe start, ready for targets.
  virtual void Energize() = 0;
  virtual void Deenergize() = 0;
  // Starts a move to an absolute axis angle with the given speed and acceleration.
  virtual void MoveTo(double position_deg, double speed_deg_s, double accel_deg_s2) = 0;
  // Blocks until the axis is within tolerance_deg of its target and stopped; DeviceError on a
  // fault (stall, disconnect, controller error), TimeoutError after timeout_s.
  virtual void WaitUntilThere(double tolerance_deg, double timeout_s) = 0;
  // Homes to the switch (where the rig has one, home_switch: true); the position is 0
  // afterwards. A capture homes every such axis before its first move, and so does hw check.
  virtual void Home(double timeout_s) = 0;
  virtual AxisState State() = 0;
};

}  // namespace srf::hw
