#pragma once
// A scan captured on a simulated rig against the simulator's truth, where the comparison needs
// the build stage's files (`srf run` and `srf sim compare`).

#include "core/calibrated_rig.h"
#include "core/fs.h"
#include "core/geometry.h"
#include "sim/sim_world.h"
#include "sim/truth_compare.h"

namespace srf::pipeline {

// hull/masks and hull/surfels.ply of `scan` against the truth (sim/truth_compare.h), with the
// scan's calibration `rig`; InputError naming a missing or unreadable file.
sim::HullTruthComparison CompareScanHull(const fs::path& scan, sim::SimWorld& world,
                                         const CalibratedRig& rig, const Rigid3d& est_from_true,
                                         int stride = 4);

}  // namespace srf::pipeline
