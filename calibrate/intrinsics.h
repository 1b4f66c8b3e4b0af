#pragma once
// Intrinsic calibration of one camera from views of a planar pattern.
//
// Initialised with OpenCV's calibrateCamera (Zhang's method plus its Levenberg-Marquardt), then
// refined with Ceres over the same model the whole project uses (core/camera.h: pinhole +
// k1, k2, p1, p2, k3), minimising sum rho(|project(K, d, cam_from_target_i * X_j) - x_ij|^2).
// rho is plain least squares by default, the objective calibrateCamera minimises, so on clean
// detections both reach the same minimum; --huber-px makes it a Huber loss that down-weights
// single bad corners. Images whose reprojection RMS exceeds `outlier_factor` times the median are
// rejected and the fit repeated. Standard deviations of the parameters come from the covariance
// of the final problem, scaled by the residual variance.

#include <array>
#include <string>
#include <vector>

#include "calibrate/pattern.h"
#include "core/camera.h"
#include "core/fs.h"
#include "core/geometry.h"

namespace srf::calibrate {

struct IntrinsicsOptions {
  bool refine_with_ceres = true;  // refine OpenCV's solution with Ceres
  double huber_px = 0.0;          // Huber loss threshold in pixels (0: plain least squares)
  double outlier_factor = 3.0;    // reject images with RMS above this times the median RMS
  double outlier_min_px = 0.5;    // ... but never for an RMS below this
  bool fix_k3 = false;            // keep k3 at 0 (few views, narrow lenses)
  bool fix_tangential = false;    // keep p1 = p2 = 0
  int min_images = 3;
  template <typename V>
  void Visit(V&& v) {
    v("refine_with_ceres", refine_with_ceres, "refine OpenCV's solution with Ceres");
    v("huber_px", huber_px, "Huber loss threshold in pixels (0: plain least squares)");
    v("outlier_factor", outlier_factor, "reject images with RMS above this times the median");
    v("outlier_min_px", outlier_min_px, "never reject an image with RMS below this");
    v("fix_k3", fix_k3, "keep k3 at 0");
    v("fix_tangential", fix_tangential, "keep p1 and p2 at 0");
    v("min_images", min_images, "fewest usable images");
  }
  std::string Check() const;
};

struct IntrinsicsResult {
  CameraIntrinsics camera;
  double rms_px = 0;                              // over all corners of the images used
  double opencv_rms_px = 0;                       // OpenCV's initial solution, same images
  std::array<double, kCameraNumParams> stddev{};  // 0 for fixed parameters
  std::vector<std::string> used;                  // image labels
  std::vector<double> image_rms_px;               // per used image
  std::vector<Rigid3d> cam_from_target;           // per used image
  std::vector<std::pair<std::string, std::string>> rejected;  // label, reason
  std::string solver_report;  // Ceres's full report of the last solve
  IntrinsicsOptions options;  // the effective options of the run
  std::string pattern;        // the pattern spec
};

// Throws InputError when fewer than min_images detections are usable.
IntrinsicsResult CalibrateIntrinsics(const std::vector<Detection>& detections,
                                     const PatternSpec& spec, int width, int height,
                                     const IntrinsicsOptions& options);

// Reads every image (.png, .jpg, .jpeg, .tif, .bmp) in a folder, detects the pattern in parallel
// with progress, and calibrates. All images must have one size (others are rejected).
IntrinsicsResult CalibrateIntrinsicsFromFolder(const std::string& folder, const PatternSpec& spec,
                                               const IntrinsicsOptions& options);

// camera.json: fx, fy, cx, cy, k1, k2, p1, p2, k3, distortion, rms, and the report fields.
std::string IntrinsicsToJson(const IntrinsicsResult& r);
// Reads a camera.json back (format, version, size and the nine parameters, every one finite);
// InputError naming the file and field.
CameraIntrinsics LoadCameraJson(const fs::path& path);

}  // namespace srf::calibrate
