#pragma once
// The surfels of the build stage (hull/surfels.ply), the renderer's rest state (paper Table I):
// per surfel a position p0, the tangent frame R0 = (u0, v0, n0) stored as modified Rodrigues
// parameters (core/geometry.h: well conditioned for every normal, |σ| ≤ 1), a radius that closes
// the surface and a reference colour. scan/surfels_ply.h reads and writes them.

#include <cstdint>
#include <string>

#include <Eigen/Core>

#include "core/fs.h"

namespace srf {

struct SurfelSet {
  Eigen::Matrix3Xd p0;                               // acq frame, metres
  Eigen::Matrix3Xd r0_mrp;                           // R0 = (u0, v0, n0) as MRPs
  Eigen::VectorXd radius;                            // metres
  Eigen::Matrix<uint8_t, 3, Eigen::Dynamic> colour;  // sRGB reference colour

  int64_t size() const { return p0.cols(); }
  void Resize(int64_t n);
  // R0 of surfel i (columns u0, v0, n0).
  Eigen::Matrix3d Frame(int64_t i) const;
  Eigen::Vector3d Normal(int64_t i) const { return Frame(i).col(2); }
  // Sets surfel i from a frame with orthonormal columns (u0, v0, n0), det +1.
  void SetFrame(int64_t i, const Eigen::Matrix3d& r0);
  // "" when sizes agree and every value is finite with radius > 0 and |σ| ≤ 1 + 1e-6.
  std::string Check() const;
};

}  // namespace srf
