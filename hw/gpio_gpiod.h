#pragma once
// The GPIO back end over libgpiod 1.6's C++ bindings (gpiod.hpp): a chip opened by name
// ("gpiochip0"), path, number or label; lines requested as outputs with a consumer name and
// released when the line object goes.

#include <memory>
#include <string>
#include <vector>

#include "hw/gpio.h"

namespace srf::hw {

// Throws DeviceError naming the chip and what to check when it cannot be opened.
std::shared_ptr<GpioChip> OpenGpiodChip(const std::string& chip);

struct GpioChipInfo {
  std::string name, label;
  int num_lines = 0;
};
// The chips libgpiod finds under /dev; empty when there are none.
std::vector<GpioChipInfo> ListGpiodChips();

}  // namespace srf::hw
