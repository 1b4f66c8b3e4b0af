#include "hw/gpio_gpiod.h"

#include <system_error>

#include <fmt/format.h>
#include <gpiod.hpp>

#include "core/error.h"

namespace srf::hw {
namespace {

class GpiodLine : public GpioLine {
 public:
  GpiodLine(gpiod::line line, std::string describe)
      : line_(std::move(line)), describe_(std::move(describe)) {}
  ~GpiodLine() override {
    try {
      line_.release();
    } catch (...) {
    }
  }
  void Set(bool on) override {
    try {
      line_.set_value(on ? 1 : 0);
    } catch (const std::exception& e) {
      throw DeviceError(describe_, fmt::format("cannot set the line: {}", e.what()));
    }
  }
  bool Get() override {
    try {
      return line_.get_value() != 0;
    } catch (const std::exception& e) {
      throw DeviceError(describe_, fmt::format("cannot read the line: {}", e.what()));
    }
  }
  std::string Describe() const override { return describe_; }

 private:
  gpiod::line line_;
  std::string describe_;
};

class GpiodChip : public GpioChip {
 public:
  explicit GpiodChip(gpiod::chip chip) : chip_(std::move(chip)) {}
  std::unique_ptr<GpioLine> RequestOutput(int offset, const std::string& consumer,
                                          bool active_low) override {
    const std::string what = fmt::format("{}:{} ({})", chip_.name(), offset, consumer);
    if (offset < 0 || offset >= num_lines())
      throw DeviceError(what,
                        fmt::format("no such line: the chip has lines 0..{}", num_lines() - 1));
    try {
      gpiod::line line = chip_.get_line(unsigned(offset));
      if (line.is_requested() || line.is_used())
        throw DeviceError(what, fmt::format("line is busy (used by \"{}\")", line.consumer()));
      gpiod::line_request req;
      req.consumer = consumer;
      req.request_type = gpiod::line_request::DIRECTION_OUTPUT;
      if (active_low) req.flags |= gpiod::line_request::FLAG_ACTIVE_LOW;
      line.request(req, 0);
      return std::make_unique<GpiodLine>(std::move(line), what);
    } catch (const DeviceError&) {
      throw;
    } catch (const std::exception& e) {
      throw DeviceError(what, fmt::format("cannot request the line as an output: {}", e.what()));
    }
  }
  std::string name() const override { return chip_.name(); }
  int num_lines() const override { return int(chip_.num_lines()); }

 private:
  gpiod::chip chip_;
};

}  // namespace

std::shared_ptr<GpioChip> OpenGpiodChip(const std::string& name) {
  try {
    return std::make_shared<GpiodChip>(gpiod::chip(name, gpiod::chip::OPEN_LOOKUP));
  } catch (const std::exception& e) {
    throw DeviceError(
        fmt::format("GPIO chip \"{}\"", name),
        fmt::format("libgpiod cannot open it ({}); looked it up as a name, path, number and label "
                    "under /dev/gpiochip*; check `ls /dev/gpiochip*` (the kernel needs "
                    "CONFIG_GPIO_CDEV), the chip name in the rig file, and access rights (the "
                    "udev rule in docs/HARDWARE.md)",
                    e.what()));
  }
}

std::vector<GpioChipInfo> ListGpiodChips() {
  std::vector<GpioChipInfo> out;
  for (auto& chip : gpiod::make_chip_iter())
    out.push_back({chip.name(), chip.label(), int(chip.num_lines())});
  return out;
}

}  // namespace srf::hw
