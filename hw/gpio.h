#pragma once
// GPIO output lines for lamps, the backlight and camera triggers. The real
// transport wraps libgpiod 1.6 or 2.x (hw/gpio_gpiod.h); the simulator implements a chip. Lines
// are requested as outputs with a consumer name and released when the object goes.

#include <memory>
#include <string>

namespace srf::hw {

class GpioLine {
 public:
  virtual ~GpioLine() = default;
  // Logical value (active_low already applied).
  virtual void Set(bool on) = 0;
  virtual bool Get() = 0;
  virtual std::string Describe() const = 0;  // "gpiochip0:17 (lamp3)"
};

class GpioChip {
 public:
  virtual ~GpioChip() = default;
  // Requests one output line, initially off; DeviceError when the line is missing or busy.
  virtual std::unique_ptr<GpioLine> RequestOutput(int offset, const std::string& consumer,
                                                  bool active_low) = 0;
  virtual std::string name() const = 0;
  virtual int num_lines() const = 0;
};

}  // namespace srf::hw
