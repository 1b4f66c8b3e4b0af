#pragma once
// SurfaceMaps of the warp-invariance tests: the identity and a rigid motion W (for which the
// paper's L is R^T: it takes deformed directions back to acq).

#include "core/geometry.h"
#include "sim/tracer.h"

namespace srf::sim::testing {

inline SurfaceMap IdentitySurfaceMap() {
  return {[](const Eigen::Vector3d& p) { return p; },
          [](const Eigen::Vector3d&, const Eigen::Vector3d&, const Eigen::Vector3d&) {
            return Eigen::Matrix3d::Identity().eval();
          }};
}

inline SurfaceMap RigidSurfaceMap(const Rigid3d& W) {
  const Eigen::Matrix3d R = W.RotationMatrix();
  return {[W](const Eigen::Vector3d& p) { return W * p; },
          [R](const Eigen::Vector3d&, const Eigen::Vector3d&, const Eigen::Vector3d&) {
            return Eigen::Matrix3d(R.transpose());
          }};
}

}  // namespace srf::sim::testing
