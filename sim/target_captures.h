#pragma once
// The captures of the calibration target and the mirror sphere (docs/FORMATS.md, "The scan
// folder's files"), made from the simulated world through the sensor model: each image is exposed
// `exposures` times (the first just below saturation, each next `exposure_ratio` times longer),
// and every sample takes the longest exposure that is not saturated, converted back to radiance
// by the sensor's known response. This stands in for acquisition's brackets and HDR merge where a
// test needs targets/ without running the capture:
//   targets/target/<cam>/sSSS.exr     the target at every table step, every lamp on (arm at 0)
//   targets/sphere/<cam>/aAA_lLL.exr  the mirror sphere at table step 0, one lamp at a time

#include <cstdint>
#include <vector>

#include "core/calibrated_rig.h"
#include "core/fs.h"
#include "core/image.h"
#include "sim/sim_world.h"

namespace srf::sim {

struct TargetCaptureOptions {
  bool target = true;
  bool sphere = true;
  int exposures = 3;
  double exposure_ratio = 16;
  uint64_t seed = 11;
};

// A merged capture of what camera `camera` sees in state s.
Image CaptureMerged(SimWorld& world, int camera, const WorldSnapshot& s, int exposures,
                    double exposure_ratio, uint64_t seed);

// A folder of 8-bit PNGs for `srf calibrate intrinsics`: the rig's target held in front of camera
// `camera` at `views` random poses (0.7 to 1.2 m away, tilted up to 40 degrees about each axis,
// rolled up to 30, every corner inside the image), lit from beside the camera, exposed through
// the sensor model and tone-mapped (peak to 90% white, sRGB). Returns the boards' poses
// (cam_from_target) in file order, view_NN.png.
std::vector<Rigid3d> WriteIntrinsicsCaptures(SimWorld& world, int camera, const fs::path& dir,
                                             int views, uint64_t seed);

// A calibrated rig against the simulator's truth, after removing the yaw of the acq frame about
// the table axis (a calibration's gauge, e.g. camera 0's centre in the x-z plane, need not be
// the simulator's): the largest errors over every view and, at a few steps, every lamp direction
// (seen from the acq origin).
struct TruthComparison {
  double rotation_deg = 0, centre_m = 0, focal_rel = 0, lamp_deg = 0;
  Rigid3d est_from_true;  // the gauge yaw removed: true acq points to the calibration's acq
};
TruthComparison CompareWithTruth(const SimWorld& world, const CalibratedRig& rig);

// Writes targets/ into the scan folder at root (which must exist).
void WriteTargetCaptures(SimWorld& world, const fs::path& root,
                         const TargetCaptureOptions& options = {});

}  // namespace srf::sim
