#pragma once
// A scan folder made from the simulator's truth, without devices or sensor: for testing and
// measuring the stages after acquisition on data whose answer is known. Writes what acquisition
// and calibration would (docs/FORMATS.md, "The scan folder's files"): rig.yaml, hdr/ (true linear
// radiance of every view under every lamp direction, half-float EXR), background/ (the empty
// table with every lamp on, and backlit plates where the rig has a backlight) and calib/rig.json
// (the true calibration), plus truth/ (the object's mask per view as PNG, 255 inside), which a
// real scan does not have.

#include <string>

#include "core/calibrated_rig.h"
#include "core/fs.h"
#include "sim/sim_world.h"

namespace srf::sim {

struct TruthScanOptions {
  bool hdr = true;          // object under every lamp direction
  bool backgrounds = true;  // empty-table plates
  bool calibration = true;  // calib/rig.json from the true rig
  bool masks = true;        // truth/masks/<cam>/sSSS.png
};

// The true calibration: every view's true camera, lamps as true positions (near).
CalibratedRig TrueCalibration(const SimWorld& world);

// Writes the scan into `root` (absent or empty; created with scan.json). `rig_yaml` is the rig
// file's text, copied to rig.yaml. Throws InputError if root is not empty.
void WriteTruthScan(SimWorld& world, const std::string& rig_yaml, const fs::path& root,
                    const TruthScanOptions& options = {});

}  // namespace srf::sim
