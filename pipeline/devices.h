#pragma once
// The devices a capture runs on, as `srf acquire` and `srf run` set them up: the back ends a rig
// names (hw/devices.h), or, for a rig with simulated devices, the simulator's (one simulated
// world, its devices on one clock scaled `sim_speed` times faster than real time, the simulated
// operator); the console operator for a real rig.

#include "acquire/capture.h"
#include "core/rig.h"

namespace srf::pipeline {

// True when any device of the rig has the "sim" back end.
bool UsesSimulatedDevices(const Rig& rig);

struct DeviceSetup {
  double sim_speed = 20;  // simulated rigs: how many times faster than real time (1 to 100)
  bool yes = false;       // real rigs: do not wait for the operator at the console
};

// Builds the rig's devices and operator, installs the lamp and Ctrl-C handlers, and runs
// acquire::Capture(request) with them (request.registry, clock, op and stop are set here).
// InputError for a sim_speed outside 1 to 100 on a simulated rig.
acquire::CaptureSummary CaptureOnRig(const Rig& rig, acquire::CaptureRequest request,
                                     const DeviceSetup& setup);

}  // namespace srf::pipeline
