#pragma once
// What `srf run` shares with the single-stage commands: a capture on the devices a rig names
// (its simulated ones for a sim rig), as `srf acquire` runs it; a scan's hull against the truth
// of its simulated rig, as `srf sim compare` measures it.

#include <memory>

#include "acquire/capture.h"
#include "core/calibrated_rig.h"
#include "core/fs.h"
#include "core/rig.h"
#include "sim/sim_world.h"
#include "sim/truth_compare.h"

namespace srf::cli {

struct DeviceSetup {
  double sim_speed = 20;  // simulated rigs: how many times faster than real time
  bool yes = false;       // real rigs: do not wait for the operator at the console
};

// Builds the rig's devices and operator, installs the lamp and Ctrl-C handlers, and runs
// acquire::Capture(request) with them (request.registry, clock, op and stop are set here).
acquire::CaptureSummary CaptureOnRig(const Rig& rig, acquire::CaptureRequest request,
                                     const DeviceSetup& setup);

// hull/masks and hull/surfels.ply of `scan` against the truth (sim/truth_compare.h), with the
// scan's calibration `rig`; InputError naming a missing or unreadable file.
sim::HullTruthComparison CompareScanHull(const fs::path& scan, sim::SimWorld& world,
                                         const CalibratedRig& rig, const Rigid3d& est_from_true,
                                         int stride = 4);

}  // namespace srf::cli
