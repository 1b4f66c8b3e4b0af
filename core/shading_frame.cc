#include "core/shading_frame.h"

#include <cmath>
#include <numbers>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/SVD>

namespace srf {
namespace {

constexpr double kInvSqrt2 = 1.0 / std::numbers::sqrt2;

bool AllFinite(const Eigen::Vector3d& a) { return a.allFinite(); }

// F with R0 Fᵀ = Qᵀ, Q the rotation nearest to J ≈ (u, v, w) R0ᵀ: F = Q R0.
Eigen::Matrix3d NearestRotationFrame(const Eigen::Vector3d& u, const Eigen::Vector3d& v,
                                     const Eigen::Vector3d& w, const Eigen::Matrix3d& r0) {
  if (u.norm() < kMinStretch && v.norm() < kMinStretch && w.norm() < kMinStretch) return r0;
  Eigen::Matrix3d uvw;
  uvw << u, v, w;
  const Eigen::Matrix3d j = uvw * r0.transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(j, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  const Eigen::Matrix3d q = svd.matrixU() * d * svd.matrixV().transpose();
  return q * r0;
}

}  // namespace

const char* FrameFallbackName(FrameFallback f) {
  switch (f) {
    case FrameFallback::kNone:
      return "none";
    case FrameFallback::kMirrored:
      return "mirrored";
    case FrameFallback::kCollapsed:
      return "collapsed";
    case FrameFallback::kFolded:
      return "folded";
    case FrameFallback::kNonFinite:
      return "non-finite";
  }
  return "?";
}

FrameFallback WarpedFrame(const Eigen::Vector3d& u, const Eigen::Vector3d& v,
                          const Eigen::Vector3d& w, const Eigen::Matrix3d& r0,
                          Eigen::Matrix3d* frame, FrameConstruction construction) {
  if (!AllFinite(u) || !AllFinite(v) || !AllFinite(w) || !r0.allFinite()) {
    *frame = r0.allFinite() ? r0 : Eigen::Matrix3d::Identity();
    return FrameFallback::kNonFinite;
  }
  const double lu = u.norm(), lv = v.norm();
  const Eigen::Vector3d cross = u.cross(v);
  const double lc = cross.norm();
  if (lu < kMinStretch || lv < kMinStretch || lc < kMinSine * lu * lv) {
    *frame = NearestRotationFrame(u, v, w, r0);
    return lu >= kMinStretch && lv >= kMinStretch && u.dot(v) < 0 ? FrameFallback::kFolded
                                                                  : FrameFallback::kCollapsed;
  }
  Eigen::Vector3d n = cross / lc;  // eq. 7
  FrameFallback result = FrameFallback::kNone;
  // det J = (u×v)·w; a relative margin keeps a singular normal derivative (det J = 0 up to
  // rounding) on the regular path.
  if (cross.dot(w) < -kMinSine * lc * w.norm()) {
    n = -n;
    result = FrameFallback::kMirrored;
  }
  if (construction == FrameConstruction::kPolar && result == FrameFallback::kNone) {
    const Eigen::Vector3d e1 = u / lu;
    const Eigen::Vector3d e2 = n.cross(e1);
    const double b = e1.dot(v), d = e2.dot(v);  // d = |u×v|/|u| > 0 on this path
    const double c = lu + d, h = std::hypot(c, b);
    const double cos_t = c / h, sin_t = -b / h;
    frame->col(0) = cos_t * e1 + sin_t * e2;
    frame->col(1) = cos_t * e2 - sin_t * e1;
    frame->col(2) = n;
    return result;
  }
  const Eigen::Vector3d b = u / lu + v / lv;  // eq. 8; |b| = 2 cos(α/2) ≥ kMinSine here
  const Eigen::Vector3d bn = b / b.norm();
  const Eigen::Vector3d side = bn.cross(n);
  frame->col(0) = (bn + side) * kInvSqrt2;  // eq. 9
  frame->col(1) = (bn - side) * kInvSqrt2;
  frame->col(2) = n;
  return result;
}

FrameFallback ShadingRotationFromJacobian(const Eigen::Matrix3d& jacobian,
                                          const Eigen::Matrix3d& r0,
                                          Eigen::Matrix3d* acq_from_object,
                                          FrameConstruction construction) {
  Eigen::Matrix3d frame;
  const FrameFallback f = WarpedFrame(jacobian * r0.col(0), jacobian * r0.col(1),
                                      jacobian * r0.col(2), r0, &frame, construction);
  *acq_from_object = (r0.allFinite() ? r0 : Eigen::Matrix3d::Identity()) * frame.transpose();
  return f;
}

}  // namespace srf
