#include "pipeline/devices.h"

#include <memory>

#include "core/error.h"
#include "hw/devices.h"
#include "hw/operator.h"
#include "hw/safe_stop.h"
#include "sim/devices/register.h"
#include "sim/devices/scaled_clock.h"
#include "sim/register_cameras.h"
#include "sim/sim_operator.h"
#include "sim/sim_world.h"

namespace srf::pipeline {

bool UsesSimulatedDevices(const Rig& rig) {
  bool sim = rig.turntable.backend == "sim" || (rig.lamp_arm && rig.lamp_arm->backend == "sim");
  for (const auto& c : rig.cameras) sim = sim || c.backend == "sim";
  for (const auto& l : rig.lamps) sim = sim || l.line.backend == "sim";
  return sim;
}

acquire::CaptureSummary CaptureOnRig(const Rig& rig, acquire::CaptureRequest req,
                                     const DeviceSetup& setup) {
  hw::InstallSafeStopSignalHandlers();
  const std::atomic<bool>* stop = acquire::InstallStopOnInterrupt();
  hw::DeviceRegistry registry = hw::RealBackends();
  std::shared_ptr<hw::Clock> clock = hw::SystemClock();
  std::unique_ptr<hw::Operator> op;
  if (UsesSimulatedDevices(rig)) {
    if (!(setup.sim_speed >= 1 && setup.sim_speed <= 100))
      throw InputError("<flags>", "--sim-speed", "a speed-up from 1 to 100");
    auto world = std::shared_ptr<sim::SimWorld>(sim::SimWorld::FromRig(rig));
    // One clock for every simulated device: the Tic driver's keep-alive thread and the cameras
    // sleep on real threads, so a scaled clock (sim/devices/scaled_clock.h), not a stepped one.
    if (!world->config().realtime) clock = sim::ScaledClock(setup.sim_speed);
    auto state = std::make_shared<sim::WorldState>(int(rig.lamps.size()));
    sim::RegisterSimDevices(&registry, rig, state, clock);
    sim::RegisterSimCameras(&registry, world, state, clock);
    op = std::make_unique<sim::SimOperator>(state);
  } else {
    op = hw::MakeConsoleOperator(setup.yes);
  }
  req.registry = &registry;
  req.clock = clock;
  req.op = op.get();
  req.stop = stop;
  return acquire::Capture(req);
}

}  // namespace srf::pipeline
