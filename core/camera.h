#pragma once
// The camera model: pinhole with OpenCV's radial-tangential distortion.
//
// Parameters, in this order (kNumParams = 9): fx, fy, cx, cy, k1, k2, p1, p2, k3.
// For a point (X, Y, Z) in the camera frame (x right, y down, z forward), with x = X/Z, y = Y/Z,
// r^2 = x^2 + y^2:
//   radial = 1 + k1 r^2 + k2 r^4 + k3 r^6
//   xd = x radial + 2 p1 x y + p2 (r^2 + 2 x^2)
//   yd = y radial + p1 (r^2 + 2 y^2) + 2 p2 x y
//   u = fx xd + cx,  v = fy yd + cy
// This is cv::projectPoints with (k1, k2, p1, p2, k3), and COLMAP's FULL_OPENCV model with
// k4 = k5 = k6 = 0 (OPENCV when k3 = 0). Pixel centres: the first pixel's centre is (0, 0) here
// and in OpenCV, (0.5, 0.5) in COLMAP; ToColmap/FromColmap shift cx, cy by half a pixel.
//
// The model is written once, as templates over the parameter type, so Ceres can differentiate
// it with jets and the calibration and the renderer share it.

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace srf {

inline constexpr int kCameraNumParams = 9;

template <typename T>
inline void DistortNormalized(const T* params, const T& x, const T& y, T* xd, T* yd) {
  const T& k1 = params[4];
  const T& k2 = params[5];
  const T& p1 = params[6];
  const T& p2 = params[7];
  const T& k3 = params[8];
  const T r2 = x * x + y * y;
  const T radial = T(1) + r2 * (k1 + r2 * (k2 + r2 * k3));
  *xd = x * radial + T(2) * p1 * x * y + p2 * (r2 + T(2) * x * x);
  *yd = y * radial + p1 * (r2 + T(2) * y * y) + T(2) * p2 * x * y;
}

// Projects p_in_cam to pixel coordinates. The caller rejects points with Z <= 0.
template <typename T>
inline void ProjectPoint(const T* params, const T* p_in_cam, T* uv) {
  const T x = p_in_cam[0] / p_in_cam[2];
  const T y = p_in_cam[1] / p_in_cam[2];
  T xd, yd;
  DistortNormalized(params, x, y, &xd, &yd);
  uv[0] = params[0] * xd + params[2];
  uv[1] = params[1] * yd + params[3];
}

struct CameraIntrinsics {
  int width = 0;
  int height = 0;
  // fx, fy, cx, cy, k1, k2, p1, p2, k3.
  std::array<double, kCameraNumParams> params{};

  static CameraIntrinsics Pinhole(int width, int height, double fx, double fy, double cx,
                                  double cy);

  double fx() const { return params[0]; }
  double fy() const { return params[1]; }
  double cx() const { return params[2]; }
  double cy() const { return params[3]; }
  bool HasDistortion() const;

  // Pixel coordinates of a point in the camera frame; false when it is behind the camera.
  bool Project(const Eigen::Vector3d& p_in_cam, Eigen::Vector2d* uv) const;
  // The normalized image point (x, y, 1) whose projection is uv: the ray through that pixel.
  // Inverts the distortion by Newton iteration; accurate to 1e-12 in normalized coordinates
  // inside the image for distortion a real lens has (monotonic over the field of view).
  Eigen::Vector3d Unproject(const Eigen::Vector2d& uv) const;

  // COLMAP's model name and parameter list for this camera (half-pixel shift included).
  std::string ColmapModel() const;
  std::vector<double> ColmapParams() const;
  // Builds intrinsics from a COLMAP camera: SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL,
  // OPENCV, or FULL_OPENCV with k4 = k5 = k6 = 0. Throws InputError naming `where` otherwise.
  static CameraIntrinsics FromColmap(const std::string& model, const std::vector<double>& params,
                                     int width, int height, const std::string& where);
};

}  // namespace srf
