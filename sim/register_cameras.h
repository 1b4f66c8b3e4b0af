#pragma once
// Registers the simulated cameras under the back end name "sim" in hw's device registry, so a sim
// rig opens through the same hw::OpenRig as a real one. The cameras share `state` with the
// simulated Tics and GPIO chip (sim/devices/register.h): what the table, the arm and the lamps do
// is what the cameras see.

#include <memory>

#include "hw/clock.h"
#include "hw/devices.h"
#include "sim/sim_world.h"
#include "sim/world_state.h"

namespace srf::sim {

void RegisterSimCameras(hw::DeviceRegistry* registry, std::shared_ptr<SimWorld> world,
                        std::shared_ptr<WorldState> state, std::shared_ptr<hw::Clock> clock);

}  // namespace srf::sim
