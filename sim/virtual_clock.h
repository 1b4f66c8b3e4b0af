#pragma once
// A clock for simulated devices that never sleeps: SleepFor advances its time at once, so a
// capture that would take hours of exposure, readout and motion runs as fast as the rendering
// (`realtime: false`). Thread-safe; each sleeper advances the shared time by its own amount.

#include <mutex>

#include "hw/clock.h"

namespace srf::sim {

class VirtualClock : public hw::Clock {
 public:
  explicit VirtualClock(double start_s = 0) : now_(start_s) {}
  double Now() const override;
  void SleepFor(double seconds) override;

 private:
  mutable std::mutex mu_;
  double now_;
};

}  // namespace srf::sim
