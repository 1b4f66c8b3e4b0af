#pragma once
// A simulated Pololu Tic: the device side of hw::UsbControlTransport, byte for byte
// (hw/tic_protocol.h). It implements the firmware behaviour the driver relies on:
//   - motion: a trapezoid profile towards the target position, limited by max speed, max accel
//     and max decel, integrated in 1 ms steps; the position variable is the integer microstep;
//   - the command timeout: 1000 ms after the last command (reads of variables do not count) the
//     Tic sets "command timeout" and "safe start violation" and decelerates to a stop;
//   - safe start: set at power-up and after a timeout; the motor only moves once "exit safe start"
//     has cleared it and no other error is set;
//   - energize / de-energize (de-energized sets "intentionally de-energized" and makes the
//     position uncertain); halt and set position; homing towards a switch at a set position;
//   - faults: a stall (the motor stops, "motor driver error") and a disconnect (every transfer
//     fails as libusb's LIBUSB_ERROR_NO_DEVICE would).
// The state is advanced from the clock at every transfer, so no thread runs it. Every transfer is
// recorded for tests. When given a WorldState, the axis angle is written into it.

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "hw/clock.h"
#include "hw/usb.h"
#include "sim/world_state.h"

namespace srf::sim {

enum class WorldAxis { kNone, kTable, kArm };

struct SimTicOptions {
  std::string serial = "00000001";
  uint16_t product_id = 0x00B3;  // Tic T825
  // The home switch, in microsteps from the power-up position (0 = where it starts).
  int32_t home_switch_steps = -800;
  double homing_speed_steps_s = 4000;
  // Which world angle this Tic drives, and how microsteps map to axis degrees.
  WorldAxis world_axis = WorldAxis::kNone;
  double steps_per_degree = 1;
  int direction = 1;
  // Faults from the rig file (sim.axis_faults): at the n-th "set target position" command
  // (0-based) the motor stalls (it stays where it is, "motor driver error") or the controller
  // disconnects (that command is accepted, every later transfer fails). -1: never.
  int stall_at_move = -1;
  int disconnect_at_move = -1;
};

struct RecordedTransfer {
  double t = 0;  // clock time
  uint8_t request_type = 0, request = 0;
  uint16_t value = 0, index = 0, length = 0;
};

class SimTic : public std::enable_shared_from_this<SimTic> {
 public:
  SimTic(std::shared_ptr<hw::Clock> clock, SimTicOptions options,
         std::shared_ptr<WorldState> world = nullptr);

  // A transport to hand to the driver (hw::OpenTicAxis); it forwards to this Tic.
  std::unique_ptr<hw::UsbControlTransport> Connect();

  int ControlTransfer(uint8_t request_type, uint8_t request, uint16_t value, uint16_t index,
                      uint8_t* data, uint16_t length, int timeout_ms);
  std::string Describe() const;

  // Faults.
  void InjectStall();
  void Disconnect();

  std::vector<RecordedTransfer> Transfers() const;
  void ClearTransfers();
  // Truth, advanced to now: position in microsteps (fractional), velocity in microsteps/s.
  double PositionSteps();
  double VelocityStepsS();
  uint16_t Errors();
  bool Energized();
  // Clock time at which the motor last came to rest on its target position (-1: never).
  double ArrivedAt();

 private:
  void AdvanceTo(double t);
  void Step(double dt);
  // One step of the trapezoid towards target; true when it has come to rest there.
  bool Approach(double target, double vmax, double dt);
  void Command(uint8_t request, uint16_t value, uint16_t index);
  void FillVariables(uint8_t* block) const;
  void PublishWorld();
  bool CanMove() const;

  std::shared_ptr<hw::Clock> clock_;
  SimTicOptions options_;
  std::shared_ptr<WorldState> world_;
  mutable std::mutex mu_;
  std::vector<RecordedTransfer> transfers_;

  double t_ = 0;  // simulated up to this clock time
  double last_command_t_ = 0;
  bool disconnected_ = false, stalled_ = false;
  int moves_ = 0;  // set-target-position commands received
  void StallLocked();
  bool energized_ = false, uncertain_ = true, homing_ = false;
  uint16_t errors_ = 0;
  uint32_t errors_occurred_ = 0;
  uint8_t planning_mode_ = 0, step_mode_ = 0, current_limit_ = 0;
  double position_ = 0, velocity_ = 0;  // microsteps, microsteps/s
  double arrived_t_ = -1;
  int32_t target_ = 0;
  uint32_t max_speed_ = 2'000'000;  // microsteps per 10000 s (200 steps/s)
  uint32_t starting_speed_ = 0;
  uint32_t max_accel_ = 40'000, max_decel_ = 40'000;  // microsteps/s per 100 s (400 steps/s^2)
};

}  // namespace srf::sim
