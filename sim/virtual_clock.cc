#include "sim/virtual_clock.h"

namespace srf::sim {

double VirtualClock::Now() const {
  std::lock_guard lock(mu_);
  return now_;
}

void VirtualClock::SleepFor(double seconds) {
  if (!(seconds > 0)) return;
  std::lock_guard lock(mu_);
  now_ += seconds;
}

}  // namespace srf::sim
