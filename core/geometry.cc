#include "core/geometry.h"

#include <cmath>

#include "core/check.h"

namespace srf {

Rigid3d Rigid3d::FromMatrix(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  return {Eigen::Quaterniond(R).normalized(), t};
}

Rigid3d Rigid3d::LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                        const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d x = z.cross(up);
  CHECK_MSG(x.norm() > 1e-9, "LookAt: view direction parallel to up");
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d world_from_cam;
  world_from_cam << x, y, z;
  const Eigen::Matrix3d cam_from_world = world_from_cam.transpose();
  return FromMatrix(cam_from_world, -(cam_from_world * eye));
}

Eigen::Matrix<double, 3, 4> Rigid3d::Matrix3x4() const {
  Eigen::Matrix<double, 3, 4> m;
  m.leftCols<3>() = RotationMatrix();
  m.col(3) = translation;
  return m;
}

Rigid3d RotationAboutZ(double angle) {
  return {Eigen::Quaterniond(Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ())),
          Eigen::Vector3d::Zero()};
}

double RotationAngleBetween(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  // 2 atan2(|vec|, |w|) is accurate near 0, where 2 acos(|a.b|) loses half its digits.
  const Eigen::Quaterniond r = a.normalized().conjugate() * b.normalized();
  return 2.0 * std::atan2(r.vec().norm(), std::abs(r.w()));
}

Eigen::Vector3d RotationToMrp(const Eigen::Quaterniond& q_in) {
  Eigen::Quaterniond q = q_in.normalized();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  return q.vec() / (1.0 + q.w());
}

Eigen::Quaterniond MrpToRotation(const Eigen::Vector3d& sigma) {
  const double s2 = sigma.squaredNorm();
  const double inv = 1.0 / (1.0 + s2);
  const Eigen::Vector3d v = 2.0 * inv * sigma;
  return Eigen::Quaterniond((1.0 - s2) * inv, v.x(), v.y(), v.z());
}

Eigen::Quaterniond FrameToRotation(const Eigen::Vector3d& u, const Eigen::Vector3d& v,
                                   const Eigen::Vector3d& n) {
  Eigen::Matrix3d R;
  R << u, v, n;
  CHECK_MSG((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-6,
            "frame not orthonormal");
  CHECK_MSG(R.determinant() > 0, "frame not right-handed");
  return Eigen::Quaterniond(R).normalized();
}

void TangentFrame(const Eigen::Vector3d& n, Eigen::Vector3d* u, Eigen::Vector3d* v) {
  // Duff et al., "Building an Orthonormal Basis, Revisited" (JCGT 2017): branch on the sign of
  // n.z so the denominator 1 + |n.z| never falls below 1.
  const double sign = std::copysign(1.0, n.z());
  const double a = -1.0 / (sign + n.z());
  const double b = n.x() * n.y() * a;
  *u = Eigen::Vector3d(1.0 + sign * n.x() * n.x() * a, sign * b, -sign * n.x());
  *v = Eigen::Vector3d(b, sign + n.y() * n.y() * a, -n.y());
}

}  // namespace srf
