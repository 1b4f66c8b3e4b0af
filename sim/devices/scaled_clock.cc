#include "sim/devices/scaled_clock.h"

#include <chrono>
#include <thread>

namespace srf::sim {
namespace {

class Scaled : public hw::Clock {
 public:
  explicit Scaled(double speed) : speed_(speed), t0_(std::chrono::steady_clock::now()) {}
  double Now() const override {
    return speed_ * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }
  void SleepFor(double seconds) override {
    if (seconds > 0) std::this_thread::sleep_for(std::chrono::duration<double>(seconds / speed_));
  }

 private:
  double speed_;
  std::chrono::steady_clock::time_point t0_;
};

}  // namespace

std::shared_ptr<hw::Clock> ScaledClock(double speed) { return std::make_shared<Scaled>(speed); }

}  // namespace srf::sim
