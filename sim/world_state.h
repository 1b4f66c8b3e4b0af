#pragma once
// The simulated rig's shared state: what the table, the arm and the lamps are doing now. The
// simulated Tics write the axis angles, the simulated GPIO chip the lamp lines, and the simulated
// cameras read it all to render what they would see. Thread-safe.

#include <cstdint>
#include <mutex>
#include <vector>

#include "hw/operator.h"

namespace srf::sim {

struct WorldSnapshot {
  double table_deg = 0;
  double arm_deg = 0;
  std::vector<bool> lamps_on;  // by lamp index in the rig
  bool backlight_on = false;
  hw::TableContent content = hw::TableContent::kObject;  // what stands on the table
};

class WorldState {
 public:
  explicit WorldState(int num_lamps) { s_.lamps_on.assign(num_lamps, false); }
  WorldSnapshot Snapshot() const {
    std::lock_guard l(mu_);
    return s_;
  }
  template <typename F>
  void Update(F&& f) {
    std::lock_guard l(mu_);
    f(s_);
  }

 private:
  mutable std::mutex mu_;
  WorldSnapshot s_;
};

}  // namespace srf::sim
