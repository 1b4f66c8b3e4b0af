#pragma once
// The surfels of the build stage (hull/surfels.ply), the renderer's rest state (paper Table I):
// per surfel a position p0, the tangent frame R0 = (u0, v0, n0) stored as modified Rodrigues
// parameters (core/geometry.h: well conditioned for every normal, |σ| ≤ 1), a radius that closes
// the surface and a reference colour.
//
// File: binary little-endian PLY 1.0, one `vertex` element with the float properties
// x y z nx ny nz (so MeshLab and CloudCompare show a point cloud with normals), uchar
// red green blue, then the project's own float properties radius mrp_x mrp_y mrp_z. The normal
// is redundant with the MRPs (their third column) and is what other programs read.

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

// Writes the PLY atomically. Throws InputError when Check() fails (nothing is written).
void WriteSurfelsPly(const fs::path& path, const SurfelSet& surfels);
// Reads a PLY written by WriteSurfelsPly (any property order; extra properties skipped).
// InputError naming the file and the problem for a malformed, truncated or hostile file: the
// vertex count is checked against the file size before anything is allocated.
SurfelSet ReadSurfelsPly(const fs::path& path);

}  // namespace srf
