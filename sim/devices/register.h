#pragma once
// Registers the simulated steppers and GPIO chips under the back end name "sim": each "sim" axis
// is a SimTic driven by the real Tic driver (hw::OpenTicAxis), each "sim" chip a SimGpioChip
// wired to the rig's lamps and backlight, all writing into `world`. Simulated cameras are
// registered by the sim camera code, not here.

#include <memory>

#include "core/rig.h"
#include "hw/clock.h"
#include "hw/devices.h"
#include "sim/world_state.h"

namespace srf::sim {

void RegisterSimDevices(hw::DeviceRegistry* registry, const Rig& rig,
                        std::shared_ptr<WorldState> world, std::shared_ptr<hw::Clock> clock);

}  // namespace srf::sim
