#include "sim/devices/sim_tic.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <fmt/format.h>

#include "core/error.h"
#include "hw/tic_protocol.h"

namespace srf::sim {
namespace {

namespace tic = hw::tic;

// Bytes of the simulated variable block (the real Tic's is larger; reads beyond it stall).
constexpr uint16_t kBlockSize = 0x5A;
constexpr double kStepS = 0.001;

class Forwarder : public hw::UsbControlTransport {
 public:
  explicit Forwarder(std::shared_ptr<SimTic> tic) : tic_(std::move(tic)) {}
  int ControlTransfer(uint8_t request_type, uint8_t request, uint16_t value, uint16_t index,
                      uint8_t* data, uint16_t length, int timeout_ms) override {
    return tic_->ControlTransfer(request_type, request, value, index, data, length, timeout_ms);
  }
  std::string Describe() const override { return tic_->Describe(); }

 private:
  std::shared_ptr<SimTic> tic_;
};

template <typename T>
void WriteLe(uint8_t* block, int offset, T v) {
  std::memcpy(block + offset, &v, sizeof(T));
}

}  // namespace

SimTic::SimTic(std::shared_ptr<hw::Clock> clock, SimTicOptions options,
               std::shared_ptr<WorldState> world)
    : clock_(std::move(clock)), options_(std::move(options)), world_(std::move(world)) {
  t_ = last_command_t_ = clock_->Now();
  // Power-up: de-energized, safe start armed, position unknown.
  errors_ = tic::kErrIntentionallyDeenergized | tic::kErrSafeStartViolation;
  errors_occurred_ = errors_;
  PublishWorld();
}

std::unique_ptr<hw::UsbControlTransport> SimTic::Connect() {
  return std::make_unique<Forwarder>(shared_from_this());
}

std::string SimTic::Describe() const {
  const char* name = "Tic";
  for (const auto& p : tic::kProducts)
    if (p.id == options_.product_id) name = p.name;
  return fmt::format("simulated {} #{}", name, options_.serial);
}

bool SimTic::CanMove() const { return energized_ && errors_ == 0 && !stalled_; }

bool SimTic::Approach(double target, double vmax, double dt) {
  const double accel = max_accel_ / 100.0, decel = max_decel_ / 100.0;
  const double d = target - position_;
  const double dir = d >= 0 ? 1 : -1;
  const double v = velocity_;
  double v_new;
  if (v * dir < 0) {
    // Moving away from the target: brake first.
    v_new = v + dir * std::min(decel * dt, std::abs(v));
  } else {
    const double speed = std::abs(v);
    // The deceleration that stops exactly on the target: v^2 = 2 a |d|.
    const double brake = std::abs(d) > 0 ? speed * speed / (2 * std::abs(d)) : decel;
    double s;
    if (brake >= decel)
      s = std::max(0.0, speed - brake * dt);
    else if (speed > vmax)
      s = std::max(vmax, speed - decel * dt);
    else
      s = std::min(vmax, speed + accel * dt);
    v_new = dir * s;
  }
  position_ += 0.5 * (v + v_new) * dt;  // trapezoidal rule over the step
  velocity_ = v_new;
  if (std::abs(target - position_) < 0.5 && std::abs(velocity_) <= decel * dt) {
    position_ = target;
    velocity_ = 0;
    return true;
  }
  return false;
}

void SimTic::Step(double dt) {
  const double decel = max_decel_ / 100.0;
  if (stalled_ || !energized_) {
    velocity_ = 0;
    return;
  }
  if (errors_ != 0) {
    // An error decelerates the motor to a stop.
    const double v = velocity_;
    velocity_ -= std::clamp(v, -decel * dt, decel * dt);
    position_ += 0.5 * (v + velocity_) * dt;
  } else if (homing_) {
    if (Approach(options_.home_switch_steps, options_.homing_speed_steps_s, dt)) {
      // On the switch: this is position 0 from now on.
      homing_ = false;
      uncertain_ = false;
      options_.home_switch_steps -= int32_t(position_);
      position_ = 0;
      target_ = 0;
    }
  } else if (planning_mode_ == 1 && (position_ != target_ || velocity_ != 0)) {
    if (Approach(target_, max_speed_ / 10000.0, dt)) arrived_t_ = t_ + dt;
  }
}

void SimTic::AdvanceTo(double t) {
  while (t_ < t) {
    double dt = std::min(kStepS, t - t_);
    const double timeout_at = last_command_t_ + tic::kCommandTimeoutS;
    const bool timeout_pending = !(errors_ & tic::kErrCommandTimeout) && energized_;
    // At rest with nothing to do, jump ahead (up to the timeout instant, if one is pending).
    const bool idle = velocity_ == 0 && !homing_ &&
                      (!CanMove() || planning_mode_ != 1 || position_ == double(target_));
    if (idle) dt = t - t_;
    if (timeout_pending && t_ < timeout_at && t_ + dt >= timeout_at) dt = timeout_at - t_;
    Step(dt);
    t_ += dt;
    if (timeout_pending && t_ >= timeout_at) {
      errors_ |= tic::kErrCommandTimeout | tic::kErrSafeStartViolation;
      errors_occurred_ |= errors_;
      homing_ = false;
    }
  }
  PublishWorld();
}

void SimTic::PublishWorld() {
  if (!world_ || options_.world_axis == WorldAxis::kNone) return;
  const double deg = options_.direction * position_ / options_.steps_per_degree;
  world_->Update([&](WorldSnapshot& s) {
    (options_.world_axis == WorldAxis::kTable ? s.table_deg : s.arm_deg) = deg;
  });
}

void SimTic::FillVariables(uint8_t* block) const {
  std::memset(block, 0, kBlockSize);
  uint8_t state = tic::kStateNormal;
  if (!energized_)
    state = tic::kStateDeenergized;
  else if (errors_ != 0)
    state = tic::kStateSoftError;
  block[tic::kOperationState] = state;
  block[tic::kMiscFlags1] = (energized_ ? tic::kFlagEnergized : 0) |
                            (uncertain_ ? tic::kFlagPositionUncertain : 0) |
                            (homing_ ? tic::kFlagHomingActive : 0);
  WriteLe<uint16_t>(block, tic::kErrorStatus, errors_);
  WriteLe<uint32_t>(block, tic::kErrorsOccurred, errors_occurred_);
  block[tic::kPlanningMode] = planning_mode_;
  WriteLe<int32_t>(block, tic::kTargetPosition, target_);
  WriteLe<uint32_t>(block, tic::kMaxSpeed, max_speed_);
  WriteLe<uint32_t>(block, tic::kMaxDecel, max_decel_);
  WriteLe<uint32_t>(block, tic::kMaxAccel, max_accel_);
  WriteLe<int32_t>(block, tic::kCurrentPosition, int32_t(std::lround(position_)));
  WriteLe<int32_t>(block, tic::kCurrentVelocity, int32_t(std::lround(velocity_ * 10000.0)));
}

void SimTic::Command(uint8_t request, uint16_t value, uint16_t index) {
  const uint32_t arg = uint32_t(value) | (uint32_t(index) << 16);
  // Any command restarts the timeout and clears its error (safe start stays armed).
  last_command_t_ = t_;
  errors_ &= ~tic::kErrCommandTimeout;
  switch (request) {
    case tic::kSetTargetPosition: {
      planning_mode_ = 1;
      target_ = int32_t(arg);
      const int move = moves_++;
      if (move == options_.stall_at_move) StallLocked();
      if (move == options_.disconnect_at_move) disconnected_ = true;
      break;
    }
    case tic::kSetTargetVelocity:
      throw DeviceError(Describe(), "target velocity mode is not simulated (pipe stall)");
    case tic::kHaltAndSetPosition:
      velocity_ = 0;
      position_ = double(int32_t(arg));
      target_ = int32_t(arg);
      uncertain_ = false;
      homing_ = false;
      break;
    case tic::kHaltAndHold:
      velocity_ = 0;
      target_ = int32_t(std::lround(position_));
      homing_ = false;
      break;
    case tic::kGoHome:
      if (value > 1) throw DeviceError(Describe(), "go home direction must be 0 or 1 (pipe stall)");
      homing_ = true;
      uncertain_ = true;
      break;
    case tic::kResetCommandTimeout:
      break;
    case tic::kDeenergize:
      energized_ = false;
      uncertain_ = true;
      homing_ = false;
      velocity_ = 0;
      errors_ |= tic::kErrIntentionallyDeenergized;
      break;
    case tic::kEnergize:
      energized_ = true;
      errors_ &= ~tic::kErrIntentionallyDeenergized;
      break;
    case tic::kExitSafeStart:
      errors_ &= ~tic::kErrSafeStartViolation;
      break;
    case tic::kEnterSafeStart:
      errors_ |= tic::kErrSafeStartViolation;
      break;
    case tic::kSetMaxSpeed:
      max_speed_ = std::min<uint32_t>(arg, 500'000'000);
      break;
    case tic::kSetStartingSpeed:
      starting_speed_ = std::min<uint32_t>(arg, 500'000'000);
      break;
    case tic::kSetMaxAccel:
      max_accel_ = std::max<uint32_t>(arg, 100);
      break;
    case tic::kSetMaxDecel:
      max_decel_ = std::max<uint32_t>(arg, 100);
      break;
    case tic::kSetStepMode:
      step_mode_ = uint8_t(value);
      break;
    case tic::kSetCurrentLimit:
      current_limit_ = uint8_t(value);
      break;
    default:
      throw DeviceError(Describe(), fmt::format("unknown request 0x{:02X} (pipe stall)", request));
  }
  errors_occurred_ |= errors_;
}

int SimTic::ControlTransfer(uint8_t request_type, uint8_t request, uint16_t value, uint16_t index,
                            uint8_t* data, uint16_t length, int /*timeout_ms*/) {
  std::lock_guard lock(mu_);
  const double now = clock_->Now();
  transfers_.push_back({now, request_type, request, value, index, length});
  if (disconnected_)
    throw DeviceError(Describe(), "LIBUSB_ERROR_NO_DEVICE: the device was disconnected");
  AdvanceTo(now);
  if (request_type == tic::kRequestOut) {
    if (length != 0)
      throw DeviceError(Describe(),
                        fmt::format("request 0x{:02X} carries no data (pipe stall)", request));
    Command(request, value, index);
    return 0;
  }
  if (request_type != tic::kRequestIn)
    throw DeviceError(
        Describe(),
        fmt::format("bmRequestType 0x{:02X} is not a vendor request (pipe stall)", request_type));
  if (request != tic::kGetVariable && request != tic::kGetVariableAndClearErrors)
    throw DeviceError(Describe(),
                      fmt::format("unknown read request 0x{:02X} (pipe stall)", request));
  if (value != 0 || uint32_t(index) + length > kBlockSize || data == nullptr)
    throw DeviceError(Describe(), fmt::format("variable read at 0x{:02X}+{} is outside the "
                                              "{}-byte block (pipe stall)",
                                              index, length, kBlockSize));
  uint8_t block[kBlockSize];
  FillVariables(block);
  std::memcpy(data, block + index, length);
  if (request == tic::kGetVariableAndClearErrors) errors_occurred_ = 0;
  return length;
}

void SimTic::InjectStall() {
  std::lock_guard lock(mu_);
  AdvanceTo(clock_->Now());
  StallLocked();
}

void SimTic::StallLocked() {
  stalled_ = true;
  velocity_ = 0;
  errors_ |= tic::kErrMotorDriver;
  errors_occurred_ |= errors_;
}

void SimTic::Disconnect() {
  std::lock_guard lock(mu_);
  disconnected_ = true;
}

std::vector<RecordedTransfer> SimTic::Transfers() const {
  std::lock_guard lock(mu_);
  return transfers_;
}

void SimTic::ClearTransfers() {
  std::lock_guard lock(mu_);
  transfers_.clear();
}

double SimTic::PositionSteps() {
  std::lock_guard lock(mu_);
  AdvanceTo(clock_->Now());
  return position_;
}

double SimTic::VelocityStepsS() {
  std::lock_guard lock(mu_);
  AdvanceTo(clock_->Now());
  return velocity_;
}

uint16_t SimTic::Errors() {
  std::lock_guard lock(mu_);
  AdvanceTo(clock_->Now());
  return errors_;
}

double SimTic::ArrivedAt() {
  std::lock_guard lock(mu_);
  AdvanceTo(clock_->Now());
  return arrived_t_;
}

bool SimTic::Energized() {
  std::lock_guard lock(mu_);
  return energized_;
}

}  // namespace srf::sim
