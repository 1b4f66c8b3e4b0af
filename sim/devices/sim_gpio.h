#pragma once
// A simulated GPIO chip behind hw::GpioChip. Lines mapped to lamps (or the backlight) drive
// WorldState, so simulated cameras see which lamps are on. Every level change is recorded with
// its clock time, so tests can measure a trigger pulse as the "wire" saw it.

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "hw/clock.h"
#include "hw/gpio.h"
#include "sim/world_state.h"

namespace srf::sim {

struct SimGpioEdge {
  int offset = 0;
  bool level = false;  // physical level after active_low
  double t = 0;
};

struct SimGpioWiring {
  std::map<int, int> lamp_of_offset;  // line offset -> lamp index in WorldState
  int backlight_offset = -1;
};

class SimGpioChip : public hw::GpioChip, public std::enable_shared_from_this<SimGpioChip> {
 public:
  SimGpioChip(std::string name, int num_lines, SimGpioWiring wiring,
              std::shared_ptr<WorldState> world, std::shared_ptr<hw::Clock> clock);

  std::unique_ptr<hw::GpioLine> RequestOutput(int offset, const std::string& consumer,
                                              bool active_low) override;
  std::string name() const override { return name_; }
  int num_lines() const override { return num_lines_; }

  std::vector<SimGpioEdge> Edges() const;
  bool Level(int offset) const;      // physical level now
  bool Requested(int offset) const;  // held by a line object
  std::string Consumer(int offset) const;

  // Called by the line objects.
  void Drive(int offset, bool level);
  void Release(int offset);

 private:
  std::string name_;
  int num_lines_;
  SimGpioWiring wiring_;
  std::shared_ptr<WorldState> world_;
  std::shared_ptr<hw::Clock> clock_;
  mutable std::mutex mu_;
  std::vector<bool> level_;
  std::vector<std::string> consumer_;  // "" when free
  std::vector<bool> active_low_;
  std::vector<SimGpioEdge> edges_;
};

}  // namespace srf::sim
