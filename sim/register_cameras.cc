#include "sim/register_cameras.h"

#include <fmt/format.h>

#include "core/error.h"
#include "sim/sim_camera.h"

namespace srf::sim {

void RegisterSimCameras(hw::DeviceRegistry* registry, std::shared_ptr<SimWorld> world,
                        std::shared_ptr<WorldState> state, std::shared_ptr<hw::Clock> clock) {
  registry->RegisterCamera(
      "sim", [world, state, clock](const CameraConfig& config) -> std::unique_ptr<hw::Camera> {
        const auto& cams = world->true_rig().cameras;
        for (size_t c = 0; c < cams.size(); ++c)
          if (cams[c].id == config.id)
            return std::make_unique<SimCamera>(world, state, int(c), clock);
        throw DeviceError(fmt::format("camera {}", config.id), "not a camera of the simulated rig");
      });
}

}  // namespace srf::sim
