#pragma once
// Time for device code. Drivers sleep and read time only through a Clock, so the same driver
// code runs against real hardware (SystemClock) and against simulated devices, which may run on
// a virtual clock that does not sleep (sim/, `--realtime` off).

#include <memory>

namespace srf::hw {

class Clock {
 public:
  virtual ~Clock() = default;
  // Seconds since an arbitrary origin, monotonic.
  virtual double Now() const = 0;
  virtual void SleepFor(double seconds) = 0;
};

// The steady wall clock; SleepFor really sleeps.
std::shared_ptr<Clock> SystemClock();

}  // namespace srf::hw
