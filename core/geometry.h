#pragma once
// Rigid transforms and rotation storage.
//
// Naming (ARCHITECTURE.md section 3): a transform is dst_from_src and maps a point p_in_src to
// p_in_dst = dst_from_src * p_in_src. Composition reads right to left:
//   cam_from_acq = cam_from_rig * rig_from_acq.
//
// Rigid3d stores an Eigen unit quaternion and a translation. Eigen keeps the quaternion's
// coefficients as (x, y, z, w) in memory, so rotation.coeffs().data() is a 4-double Ceres
// parameter block for ceres::EigenQuaternionManifold and translation.data() a 3-double block.
// The templated TransformPoint below evaluates the same map on raw arrays for Ceres jets.

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace srf {

struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& q, const Eigen::Vector3d& t) : rotation(q), translation(t) {}

  static Rigid3d FromMatrix(const Eigen::Matrix3d& R, const Eigen::Vector3d& t);
  // The pose of a camera at `eye` looking at `target`, with image rows going down along -up.
  // Returns cam_from_world for OpenCV's camera frame (x right, y down, z forward).
  static Rigid3d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                        const Eigen::Vector3d& up);

  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return rotation * p + translation; }
  Rigid3d operator*(const Rigid3d& b) const {
    return {(rotation * b.rotation).normalized(), rotation * b.translation + translation};
  }
  Rigid3d Inverse() const {
    const Eigen::Quaterniond inv = rotation.conjugate();
    return {inv, -(inv * translation)};
  }
  Eigen::Matrix3d RotationMatrix() const { return rotation.toRotationMatrix(); }
  Eigen::Matrix<double, 3, 4> Matrix3x4() const;
  // For cam_from_world: the camera centre in world coordinates.
  Eigen::Vector3d Center() const { return -(rotation.conjugate() * translation); }
};

// A rotation about the z axis (the turntable axis in the acq frame) by `angle` radians.
Rigid3d RotationAboutZ(double angle);

// Angle in radians of the rotation that takes a to b.
double RotationAngleBetween(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b);

// p_out = R(q) p + t for q = (x, y, z, w) in Eigen's memory order; T may be a Ceres jet.
template <typename T>
inline void TransformPoint(const T* q_xyzw, const T* t, const T* p, T* out) {
  const T& x = q_xyzw[0];
  const T& y = q_xyzw[1];
  const T& z = q_xyzw[2];
  const T& w = q_xyzw[3];
  // v' = v + 2w (q x v) + 2 q x (q x v), with q the vector part; valid for a unit quaternion.
  const T cx = y * p[2] - z * p[1];
  const T cy = z * p[0] - x * p[2];
  const T cz = x * p[1] - y * p[0];
  const T ccx = y * cz - z * cy;
  const T ccy = z * cx - x * cz;
  const T ccz = x * cy - y * cx;
  out[0] = p[0] + T(2) * (w * cx + ccx) + t[0];
  out[1] = p[1] + T(2) * (w * cy + ccy) + t[1];
  out[2] = p[2] + T(2) * (w * cz + ccz) + t[2];
}

// Rotation storage in three numbers that stays well conditioned for every orientation.
//
// The paper stores R0 as the Rodrigues vector k tan(theta/2), which is unbounded near 180 degrees:
// for a surfel whose normal points down (-z), every frame (u0, v0, n0) is a half-turn, so that
// form cannot be used. We store modified Rodrigues parameters instead,
//   sigma = k tan(theta/4) = q_vec / (1 + q_w),
// choosing the quaternion sign with q_w >= 0 (the "shadow set" switch), so |sigma| <= 1 always
// and the map back, q = ((1 - |s|^2), 2 s) / (1 + |s|^2), never divides by less than 1.
Eigen::Vector3d RotationToMrp(const Eigen::Quaterniond& q);
Eigen::Quaterniond MrpToRotation(const Eigen::Vector3d& sigma);

// The rotation whose columns are the frame (u, v, n); the three must be orthonormal and
// right-handed (CHECKed to 1e-6).
Eigen::Quaterniond FrameToRotation(const Eigen::Vector3d& u, const Eigen::Vector3d& v,
                                   const Eigen::Vector3d& n);

// Any orthonormal tangent pair (u, v) with u x v = n for a unit normal n, continuous except on
// a set of measure zero. Used by surfel generation and by tests.
void TangentFrame(const Eigen::Vector3d& n, Eigen::Vector3d* u, Eigen::Vector3d* v);

}  // namespace srf
