#pragma once
// What the simulator shows when the calibration target or the mirror sphere stands on the table
// instead of the object (hw::TableContent kTarget, kMirrorSphere), rendered analytically rather
// than through the tracer so that corner and highlight positions are exact to a small fraction
// of a pixel.
//
// Target: a flat chessboard (the rig's target; ChArUco boards are not simulated) at acq_from_target
// (TargetPose in the rig's sim section). Target frame (OpenCV's): origin at inner corner 0, x
// along the `cols` corners, y along the rows, z into the board (the front faces -z); inner corner
// (i, j) at (i, j, 0) * square.
// Square (i, j), i in -1..cols-1, j in -1..rows-1, covers [i, i+1] x [j, j+1] squares and is dark
// when i + j is even, so the square beyond corner 0 is dark and the one beyond the last corner
// light for a board of odd x even corners (calibration uses that to order the corners). A light
// margin of one square surrounds the squares. The back is plain grey. Lambertian, lit by the
// lamps that are on: L = albedo / pi * sum I cos(theta) / d^2. Each pixel averages 2x2 samples of
// the checker box-filtered over the sample's footprint (the analytic filtered square wave).
//
// Mirror sphere: a perfect mirror (reflectance 0.9) of the true radius and centre (rig frame, the
// table at step 0 when it was placed) reflecting a uniform room (room_radiance) and each lamp that
// is on as a small disc (lamp_radius_m), over the dark backdrop. The sphere's rim is antialiased
// by its signed distance in pixels; a lamp's highlight is placed at the exact specular point
// (the point whose normal bisects the directions to the camera and the lamp) with the energy a
// convex mirror gives it: integral over the image = 0.9 I R^2 fx fy / (4 d_lamp^2 d_cam^2)
// (the reflected solid angle of a sphere, dOmega_cam = R^2 dOmega_refl / (4 d_cam^2)).
//
// Both are blurred by the lens's point spread (Gaussian, psf_px); a highlight is splatted as
// that blur of the lamp's disc integrated over each pixel, since blurring after the pixels'
// integration would keep a sub-pixel spot's pull towards the pixel centre.

#include <vector>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/geometry.h"
#include "core/image.h"
#include "core/rig.h"
#include "sim/sim_config.h"

namespace srf::sim {

// acq_from_target of TargetPose for the rig's target (its inner-corner grid centred at center_m).
Rigid3d TargetPoseInAcq(const TargetConfig& target, const TargetPose& pose);

struct LampLight {
  Eigen::Vector3d position;  // in the frame of the object (acq for the target, rig for the sphere)
  Eigen::Vector3f intensity;
};

// Linear RGB radiance of the target seen by a camera at cam_from_acq.
Image RenderTarget(const CameraIntrinsics& camera, const Rigid3d& cam_from_acq,
                   const TargetConfig& target, const Rigid3d& acq_from_target,
                   const std::vector<LampLight>& lamps, const Eigen::Vector3f& backdrop,
                   double psf_px);

// The specular point on a sphere (centre, radius) between a viewer and a light, as its unit
// normal. false when the light is behind the sphere as seen from the viewer (no reflection).
bool SpecularNormal(const Eigen::Vector3d& centre, double radius, const Eigen::Vector3d& viewer,
                    const Eigen::Vector3d& light, Eigen::Vector3d* normal);

// Linear RGB radiance of the mirror sphere (centre, radius in the frame of cam_from_frame).
Image RenderMirrorSphere(const CameraIntrinsics& camera, const Rigid3d& cam_from_frame,
                         const Eigen::Vector3d& centre, double radius,
                         const std::vector<LampLight>& lamps, double lamp_radius_m,
                         double room_radiance, const Eigen::Vector3f& backdrop, double psf_px);

}  // namespace srf::sim
