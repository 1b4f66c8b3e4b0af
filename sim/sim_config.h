#pragma once
// The `sim:` section of a simulated rig file (core/rig.h keeps it raw; it is parsed here):
//
//   sim:
//     scene: doll                 # a name in configs/scenes, or a path to a scene .yaml
//     seed: 1                     # every random choice below derives from it
//     samples_per_pixel: 4
//     realtime: false             # sleep through exposure and readout, or run a virtual clock
//     sensor: {electrons_per_radiance_s: 2e6, full_well_e: 20000, read_noise_e: 4,
//              black_level: 0.02, shot_noise: true,
//              response: {type: gamma, gamma: 2.2}}   # or linear, or {type: table, x: [..], y:
//              [..]}
//     errors: {rotation_deg: 0.05, translation_m: 0.0005, focal_rel: 0.002, principal_px: 0.5,
//              k1: 0.002, lamp_deg: 0.3, lamp_distance_rel: 0.01, sphere_center_m: 0.0005,
//              sphere_radius_rel: 0}
//     target_pose: {tilt_deg: 30, yaw_deg: 0, center_m: [0, 0, 0.1]}   # the calibration target
//     psf_px: 0.5                  # Gaussian blur of the target and sphere images (sigma, px)
//     lamp_radius_m: 0.02          # each lamp a small emitting disc (the sphere's highlights)
//     room_radiance: 0.1           # what the mirror sphere reflects apart from the lamps
//     camera_auto: true            # cameras start with ExposureAuto, GainAuto Continuous
//     replay_frames: false         # benchmarks only: a camera renders each kind of frame once
//     faults:
//       - {camera: cam1, kind: timeout, frames: [3, 17]}   # kinds: timeout, drop, corrupt, late
//     random_faults: {probability: 0.001, seed: 7, kinds: [drop, corrupt]}
//     axis_faults:                 # the simulated Tics (sim/devices/register.cc)
//       - {axis: turntable, kind: stall, move: 3}     # kinds: stall, disconnect; move: 0-based
//
// The errors are the gap between the nominal rig (what the file says) and the true rig (what
// the simulator renders): each camera's pose and intrinsics and each lamp's direction and
// distance are perturbed by a draw of that size, so calibration has something real to find.
// The mirror sphere's centre (and radius) likewise.

#include <cstdint>
#include <string>
#include <vector>

#include "core/rig.h"
#include "sim/sensor.h"

namespace srf::sim {

struct CalibrationErrors {
  double rotation_deg = 0.05;  // per camera, about a random axis
  double translation_m = 0.0005;
  double focal_rel = 0.002;
  double principal_px = 0.5;
  double k1 = 0.002;
  double lamp_deg = 0.3;  // elevation and azimuth, each
  double lamp_distance_rel = 0.01;
  double sphere_center_m = 0.0005;  // the mirror sphere's centre, per axis
  double sphere_radius_rel = 0;
};

// Where the calibration target stands on the table (calib_objects.h renders it): the centre of
// its inner-corner grid at center_m (acq), its front normal tilt_deg above the horizontal (90:
// lying face up) and turned yaw_deg about z from the acq x axis.
struct TargetPose {
  double tilt_deg = 30;
  double yaw_deg = 0;
  Eigen::Vector3d center_m{0, 0, 0.1};
};

// late: the frame arrives only after the camera's next exposure has started (a frame held up in
// the camera or the network, as GigE Vision allows: a stream is not tied to its trigger).
enum class FaultKind { kTimeout, kDrop, kCorrupt, kLate };

struct FaultRule {
  std::string camera;  // empty: every camera
  FaultKind kind = FaultKind::kTimeout;
  std::vector<int64_t> frames;  // the camera's exposure numbers (0-based) that fail
};

struct RandomFaults {
  double probability = 0;  // per exposure
  uint64_t seed = 0;
  std::vector<FaultKind> kinds;
};

struct SimConfig {
  std::string scene = "doll";
  uint64_t seed = 1;
  int samples_per_pixel = 4;
  bool realtime = false;
  SensorConfig sensor;
  CalibrationErrors errors;
  std::vector<FaultRule> faults;
  RandomFaults random_faults;
  TargetPose target_pose;
  double psf_px = 0.5;
  double lamp_radius_m = 0.02;
  double room_radiance = 0.1;
  // Whether the simulated cameras start with SFNC ExposureAuto and GainAuto Continuous, as many
  // cameras ship (the driver must turn them Off: SimCamera).
  bool camera_auto = true;
  // For benchmarks of the capture software only: each camera renders a frame once per kind (its
  // exposure, gain and pixel format, what stands on the table, the backlight, how many lamps are
  // on) and delivers that frame again for every later exposure of the kind, whatever the angles
  // and which lamps. The frames are then not of the world's state, but the simulator's tracing
  // and sensor model no longer take the cores from the software it measures: a real camera's
  // frame reaches the host by DMA and costs it no computation.
  bool replay_frames = false;

  // The fault, if any, of exposure `frame` of camera `camera_id`.
  bool FaultAt(const std::string& camera_id, int64_t frame, FaultKind* kind) const;
};

// Parses rig.sim (absent or empty: defaults); InputError names the rig file, key and line.
SimConfig ParseSimConfig(const Rig& rig);

// The rig as the simulator renders it: the nominal rig with each camera's cam_from_rig and
// intrinsics and each lamp's elevation, azimuth and distance perturbed by config.errors,
// deterministically from config.seed. This is the truth calibration is measured against.
Rig TrueRig(const Rig& nominal, const SimConfig& config);

}  // namespace srf::sim
