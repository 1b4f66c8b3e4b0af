#include "sim/devices/sim_gpio.h"

#include <fmt/format.h>

#include "core/error.h"

namespace srf::sim {
namespace {

class SimLine : public hw::GpioLine {
 public:
  SimLine(std::shared_ptr<SimGpioChip> chip, int offset, std::string consumer, bool active_low)
      : chip_(std::move(chip)),
        offset_(offset),
        consumer_(std::move(consumer)),
        active_low_(active_low) {}
  ~SimLine() override { chip_->Release(offset_); }
  void Set(bool on) override {
    on_ = on;
    chip_->Drive(offset_, on != active_low_);
  }
  bool Get() override { return chip_->Level(offset_) != active_low_; }
  std::string Describe() const override {
    return fmt::format("{}:{} ({})", chip_->name(), offset_, consumer_);
  }

 private:
  std::shared_ptr<SimGpioChip> chip_;
  int offset_;
  std::string consumer_;
  bool active_low_;
  bool on_ = false;
};

}  // namespace

SimGpioChip::SimGpioChip(std::string name, int num_lines, SimGpioWiring wiring,
                         std::shared_ptr<WorldState> world, std::shared_ptr<hw::Clock> clock)
    : name_(std::move(name)),
      num_lines_(num_lines),
      wiring_(std::move(wiring)),
      world_(std::move(world)),
      clock_(std::move(clock)),
      level_(num_lines, false),
      consumer_(num_lines),
      active_low_(num_lines, false) {}

std::unique_ptr<hw::GpioLine> SimGpioChip::RequestOutput(int offset, const std::string& consumer,
                                                         bool active_low) {
  {
    std::lock_guard l(mu_);
    if (offset < 0 || offset >= num_lines_)
      throw DeviceError(name_, fmt::format("line {} does not exist (the chip has lines 0..{})",
                                           offset, num_lines_ - 1));
    if (!consumer_[offset].empty())
      throw DeviceError(name_,
                        fmt::format("line {} is busy (held by \"{}\")", offset, consumer_[offset]));
    consumer_[offset] = consumer.empty() ? "srf" : consumer;
    active_low_[offset] = active_low;
  }
  auto line = std::make_unique<SimLine>(shared_from_this(), offset, consumer, active_low);
  line->Set(false);  // requested as an output, initially off
  return line;
}

void SimGpioChip::Drive(int offset, bool level) {
  bool logical_on;
  {
    std::lock_guard l(mu_);
    level_[offset] = level;
    // The wiring decides polarity: an active-low lamp is lit when its wire is low.
    logical_on = level != active_low_[offset];
    edges_.push_back({offset, level, clock_ ? clock_->Now() : 0.0});
  }
  if (!world_) return;
  const auto it = wiring_.lamp_of_offset.find(offset);
  world_->Update([&](WorldSnapshot& s) {
    if (it != wiring_.lamp_of_offset.end() && it->second < int(s.lamps_on.size()))
      s.lamps_on[it->second] = logical_on;
    if (offset == wiring_.backlight_offset) s.backlight_on = logical_on;
  });
}

void SimGpioChip::Release(int offset) {
  std::lock_guard l(mu_);
  consumer_[offset].clear();
}

std::vector<SimGpioEdge> SimGpioChip::Edges() const {
  std::lock_guard l(mu_);
  return edges_;
}

bool SimGpioChip::Level(int offset) const {
  std::lock_guard l(mu_);
  return offset >= 0 && offset < num_lines_ && level_[offset];
}

bool SimGpioChip::Requested(int offset) const {
  std::lock_guard l(mu_);
  return offset >= 0 && offset < num_lines_ && !consumer_[offset].empty();
}

std::string SimGpioChip::Consumer(int offset) const {
  std::lock_guard l(mu_);
  return offset >= 0 && offset < num_lines_ ? consumer_[offset] : std::string();
}

}  // namespace srf::sim
