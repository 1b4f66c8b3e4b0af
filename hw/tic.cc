#include "hw/tic.h"

#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <limits>
#include <mutex>
#include <optional>
#include <thread>

#include <fmt/format.h>

#include "core/error.h"
#include "core/log.h"
#include "hw/tic_protocol.h"

namespace srf::hw {
namespace tic {

std::string ErrorText(uint16_t errors) {
  static const char* kNames[] = {"intentionally de-energized",
                                 "motor driver error",
                                 "low VIN",
                                 "kill switch active",
                                 "required input invalid",
                                 "serial error",
                                 "command timeout",
                                 "safe start violation",
                                 "ERR line high"};
  std::string text;
  for (int bit = 0; bit < 16; ++bit) {
    if (!(errors & (1u << bit))) continue;
    if (!text.empty()) text += ", ";
    text += bit < 9 ? std::string(kNames[bit]) : fmt::format("error bit {}", bit);
  }
  return text;
}

}  // namespace tic

namespace {

struct TicVariables {
  uint8_t operation_state = 0;
  uint8_t misc_flags = 0;
  uint16_t errors = 0;
  int32_t target_position = 0;
  int32_t current_position = 0;
  int32_t current_velocity = 0;
};

template <typename T>
T ReadLe(const uint8_t* block, int offset) {
  T v;
  std::memcpy(&v, block + offset, sizeof(T));  // little-endian host (x86-64, arm64)
  return v;
}

class TicAxis : public StepperAxis {
 public:
  TicAxis(const std::string& id, const AxisConfig& config,
          std::unique_ptr<UsbControlTransport> transport, std::shared_ptr<Clock> clock,
          TicOptions options)
      : id_(id),
        config_(config),
        transport_(std::move(transport)),
        clock_(std::move(clock)),
        options_(options) {
    name_ = fmt::format("{} ({})", id_, transport_->Describe());
    ReadVariables();
    Energize();
  }

  ~TicAxis() override { StopKeepAlive(); }

  std::string id() const override { return id_; }

  void Energize() override {
    Quick(tic::kEnergize);
    Quick(tic::kExitSafeStart);
    const TicVariables v = ReadVariables();
    if (!(v.misc_flags & tic::kFlagEnergized))
      throw DeviceError(
          name_, fmt::format("did not energize (errors: {})", OrNone(tic::ErrorText(v.errors))));
    StartKeepAlive();
  }

  void Deenergize() override {
    StopKeepAlive();
    Quick(tic::kDeenergize);
  }

  void MoveTo(double position_deg, double speed_deg_s, double accel_deg_s2) override {
    if (!(speed_deg_s > 0) || !(accel_deg_s2 > 0))
      throw DeviceError(name_, fmt::format("move needs a positive speed and acceleration, got "
                                           "{} deg/s and {} deg/s^2",
                                           speed_deg_s, accel_deg_s2));
    const double k = config_.StepsPerDegree();
    // Tic limits: max speed 500,000,000 (50 kHz); accel and decel at least 100 (1 step/s^2).
    const int64_t speed = std::llround(k * speed_deg_s * 10000.0);
    const int64_t accel = std::llround(k * accel_deg_s2 * 100.0);
    if (speed < 1 || speed > 500'000'000)
      throw DeviceError(name_,
                        fmt::format("speed {} deg/s is {} steps/s, outside the Tic's 0..50000",
                                    speed_deg_s, speed / 10000.0));
    if (accel < 100 || accel > std::numeric_limits<int32_t>::max())
      throw DeviceError(
          name_, fmt::format("acceleration {} deg/s^2 is outside the Tic's range", accel_deg_s2));
    const int32_t target = StepsFromDeg(position_deg);
    {
      // A timeout or error while holding re-arms safe start; a move is the intent to move again.
      Quick(tic::kExitSafeStart);
      Write32(tic::kSetMaxSpeed, uint32_t(speed));
      Write32(tic::kSetMaxAccel, uint32_t(accel));
      Write32(tic::kSetMaxDecel, uint32_t(accel));
      Write32(tic::kSetTargetPosition, uint32_t(target));
    }
    StartKeepAlive();
  }

  void WaitUntilThere(double tolerance_deg, double timeout_s) override {
    const double t0 = clock_->Now();
    const double tol_steps = std::max(0.5, tolerance_deg * config_.StepsPerDegree());
    int32_t last_position = std::numeric_limits<int32_t>::min();
    double last_change = t0;
    for (;;) {
      RethrowKeepAliveError();
      const TicVariables v = ReadVariables();
      if (v.errors != 0)
        throw DeviceError(
            name_, fmt::format("stopped at {:.3f} deg before reaching {:.3f} deg: {}",
                               DegFromSteps(v.current_position), DegFromSteps(v.target_position),
                               tic::ErrorText(v.errors)));
      const double now = clock_->Now();
      if (std::abs(double(v.current_position) - double(v.target_position)) <= tol_steps &&
          v.current_velocity == 0)
        return;
      if (v.current_position != last_position) {
        last_position = v.current_position;
        last_change = now;
      } else if (now - last_change > options_.stall_timeout_s) {
        throw DeviceError(name_, fmt::format("stalled at {:.3f} deg (target {:.3f} deg): no step "
                                             "for {:.1f} s",
                                             DegFromSteps(v.current_position),
                                             DegFromSteps(v.target_position), now - last_change));
      }
      if (now - t0 > timeout_s)
        throw TimeoutError(name_, fmt::format("not at {:.3f} deg after {:.1f} s (at {:.3f} deg)",
                                              DegFromSteps(v.target_position), timeout_s,
                                              DegFromSteps(v.current_position)));
      clock_->SleepFor(options_.poll_period_s);
    }
  }

  void Home(double timeout_s) override {
    if (!config_.home_switch)
      throw DeviceError(name_, "has no home switch (home_switch: false in the rig file)");
    Quick(tic::kExitSafeStart);
    Write7(tic::kGoHome, options_.home_forward ? 1 : 0);
    StartKeepAlive();
    const double t0 = clock_->Now();
    // The Tic raises the homing flag (and position uncertain) as it takes the command, so the
    // first read after it already shows homing; done when both have fallen.
    for (;;) {
      RethrowKeepAliveError();
      const TicVariables v = ReadVariables();
      if (v.errors != 0) throw DeviceError(name_, "homing failed: " + tic::ErrorText(v.errors));
      if (!(v.misc_flags & (tic::kFlagHomingActive | tic::kFlagPositionUncertain))) return;
      if (clock_->Now() - t0 > timeout_s)
        throw TimeoutError(name_, fmt::format("homing did not finish in {:.1f} s", timeout_s));
      clock_->SleepFor(options_.poll_period_s);
    }
  }

  AxisState State() override {
    const TicVariables v = ReadVariables();
    AxisState s;
    s.position_deg = DegFromSteps(v.current_position);
    s.target_deg = DegFromSteps(v.target_position);
    s.velocity_deg_s = config_.direction * v.current_velocity / 10000.0 / config_.StepsPerDegree();
    s.energized = v.misc_flags & tic::kFlagEnergized;
    s.homing = v.misc_flags & tic::kFlagHomingActive;
    s.position_uncertain = v.misc_flags & tic::kFlagPositionUncertain;
    s.errors = v.errors;
    s.error_text = tic::ErrorText(v.errors);
    return s;
  }

 private:
  static std::string OrNone(const std::string& s) { return s.empty() ? "none" : s; }

  int32_t StepsFromDeg(double deg) const {
    const double steps = std::round(config_.direction * config_.StepsPerDegree() * deg);
    if (!(std::abs(steps) <= double(std::numeric_limits<int32_t>::max())))
      throw DeviceError(name_,
                        fmt::format("{} deg is outside the Tic's 32-bit position range", deg));
    return int32_t(steps);
  }
  double DegFromSteps(int32_t steps) const {
    return config_.direction * steps / config_.StepsPerDegree();
  }

  int Transfer(uint8_t type, uint8_t request, uint16_t value, uint16_t index, uint8_t* data,
               uint16_t length) {
    std::lock_guard lock(transfer_mu_);
    try {
      return transport_->ControlTransfer(type, request, value, index, data, length,
                                         options_.transfer_timeout_ms);
    } catch (const DeviceError& e) {
      throw DeviceError(name_, fmt::format("request 0x{:02X} failed: {}", request, e.what()));
    }
  }
  void Quick(uint8_t command) { Transfer(tic::kRequestOut, command, 0, 0, nullptr, 0); }
  void Write7(uint8_t command, uint8_t value) {
    Transfer(tic::kRequestOut, command, value, 0, nullptr, 0);
  }
  void Write32(uint8_t command, uint32_t value) {
    Transfer(tic::kRequestOut, command, uint16_t(value & 0xFFFF), uint16_t(value >> 16), nullptr,
             0);
  }

  TicVariables ReadVariables() {
    uint8_t block[tic::kVariableBlockSize] = {};
    const int n =
        Transfer(tic::kRequestIn, tic::kGetVariable, 0, 0, block, tic::kVariableBlockSize);
    if (n != tic::kVariableBlockSize)
      throw DeviceError(
          name_, fmt::format("variable read returned {} of {} bytes", n, tic::kVariableBlockSize));
    TicVariables v;
    v.operation_state = block[tic::kOperationState];
    v.misc_flags = block[tic::kMiscFlags1];
    v.errors = ReadLe<uint16_t>(block, tic::kErrorStatus);
    v.target_position = ReadLe<int32_t>(block, tic::kTargetPosition);
    v.current_position = ReadLe<int32_t>(block, tic::kCurrentPosition);
    v.current_velocity = ReadLe<int32_t>(block, tic::kCurrentVelocity);
    return v;
  }

  void StartKeepAlive() {
    if (options_.keepalive_period_s <= 0 || keepalive_.joinable()) return;
    stop_ = false;
    keepalive_ = std::thread([this] {
      double next = clock_->Now() + options_.keepalive_period_s;
      while (!stop_) {
        // Sleep in short slices so that stopping does not wait a whole period.
        const double slice = std::min(options_.poll_period_s, next - clock_->Now());
        if (slice > 0) {
          clock_->SleepFor(slice);
          continue;
        }
        try {
          Quick(tic::kResetCommandTimeout);
        } catch (const DeviceError& e) {
          std::lock_guard l(error_mu_);
          keepalive_error_ = e.what();
          return;
        }
        next += options_.keepalive_period_s;
      }
    });
  }
  void StopKeepAlive() {
    stop_ = true;
    if (keepalive_.joinable()) keepalive_.join();
  }
  void RethrowKeepAliveError() {
    std::lock_guard l(error_mu_);
    if (keepalive_error_) throw DeviceError(name_, "keep-alive failed: " + *keepalive_error_);
  }

  std::string id_, name_;
  AxisConfig config_;
  std::unique_ptr<UsbControlTransport> transport_;
  std::shared_ptr<Clock> clock_;
  TicOptions options_;
  std::mutex transfer_mu_;
  std::thread keepalive_;
  std::atomic<bool> stop_{false};
  std::mutex error_mu_;
  std::optional<std::string> keepalive_error_;
};

}  // namespace

std::unique_ptr<StepperAxis> OpenTicAxis(const std::string& id, const AxisConfig& config,
                                         std::unique_ptr<UsbControlTransport> transport,
                                         std::shared_ptr<Clock> clock, TicOptions options) {
  return std::make_unique<TicAxis>(id, config, std::move(transport), std::move(clock), options);
}

}  // namespace srf::hw
