#pragma once
// The turntable rig bundle adjustment: all cameras of the rig see a planar target
// standing on the turntable at many table steps.
//
// Model. The acq frame turns with the table: origin on the table axis, z along it. At table step
// s the table has turned by theta_s, so a target corner X (target frame) is seen by camera c at
//   x = project(K_c, d_c, cam_from_rig_c * Rz(theta_s) * acq_from_target * X).
// Unknowns: intrinsics per camera (or fixed), cam_from_rig per camera, acq_from_target, and
// theta_s per step with the stepper's reading r_s as a prior, residual (theta_s - r_s) / sigma.
// The axis is not a separate unknown: it is the z axis of the rig frame, and its direction and a
// point on it are reported in camera 0's frame. Gauge (7 freedoms): the axis is z (built into the
// model), theta_0 = r_0 is held fixed (the first step defines the acq x direction together with
// the yaw rule below), the origin's height is fixed by the target's height above the table
// (target_height_m), and the yaw about z by placing camera 0's centre in the rig's x-z plane
// (a hard residual). Robust loss: Huber on the corner residuals.
//
// A result is returned only when Ceres converged, the parameters are determined (from the
// covariance, every camera's position and focal length have small standard deviations) and the
// RMS is plausible; otherwise a
// RuntimeError says what is degenerate: "target seen edge-on", "too few table steps", ...

#include <string>
#include <vector>

#include "calibrate/pattern.h"
#include "core/camera.h"
#include "core/geometry.h"
#include "core/rig.h"

namespace srf::calibrate {

struct RigObservation {
  int camera = 0;
  int step = 0;
  std::vector<cv::Point2f> corners;
  std::vector<int> ids;
};

struct RigBaOptions {
  bool refine_intrinsics = true;
  double step_prior_deg = 0.5;  // sigma of the stepper's reading (0: angles fixed to readings)
  double huber_px = 1.5;
  double target_height_m = 0;          // height of the target frame's origin above the table top
  double max_rms_px = 10.0;            // a solution above this is reported as inconsistent
  double max_position_sigma_m = 0.01;  // a camera whose centre is less certain is undetermined
  double max_focal_sigma_rel = 0.02;   // likewise for its focal length
  int max_iterations = 200;
  template <typename V>
  void Visit(V&& v) {
    v("refine_intrinsics", refine_intrinsics, "refine each camera's intrinsics");
    v("step_prior_deg", step_prior_deg, "sigma of the table stepper's angle reading (0: fixed)");
    v("huber_px", huber_px, "Huber loss threshold on corner residuals in pixels");
    v("target_height_m", target_height_m, "height of the target origin above the table top");
    v("max_rms_px", max_rms_px, "largest plausible reprojection RMS");
    v("max_position_sigma_m", max_position_sigma_m, "largest acceptable camera position sigma");
    v("max_focal_sigma_rel", max_focal_sigma_rel, "largest acceptable relative focal sigma");
    v("max_iterations", max_iterations, "Ceres iterations");
  }
  std::string Check() const;
};

struct RigBaResult {
  std::vector<CameraIntrinsics> intrinsics;  // per camera
  std::vector<Rigid3d> cam_from_rig;         // per camera
  std::vector<double> step_deg;              // per step
  Rigid3d acq_from_target;
  Eigen::Vector3d axis_in_cam0, axis_point_in_cam0;
  double rms_px = 0;
  std::vector<double> camera_rms_px;             // per camera
  std::vector<std::vector<double>> view_rms_px;  // [camera][step], -1 where unseen
  int observations = 0;
  std::vector<double> position_sigma_m;              // per camera, from the covariance
  std::vector<double> focal_sigma_rel;               // per camera
  std::string report;                                // Ceres's full report
  std::vector<std::pair<int, int>> dropped_edge_on;  // (camera, step) of views seen edge-on

  Rigid3d CamFromAcq(int camera, int step) const;
};

// Moves the acq frame's origin by dz along the table axis (a point's new z is its old z - dz),
// e.g. onto the table top once the mirror sphere resting on it has been found. A change of gauge
// only: every projection, residual and table angle stays the same.
void MoveOriginAlongAxis(double dz, RigBaResult* result);

// rig: the nominal rig (initial intrinsics and poses, step readings from turntable.AngleDeg).
RigBaResult CalibrateRig(const Rig& rig, const PatternSpec& target,
                         const std::vector<RigObservation>& observations,
                         const RigBaOptions& options);

}  // namespace srf::calibrate
