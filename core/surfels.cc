#include "core/surfels.h"

#include <cmath>

#include <fmt/format.h>
#include <Eigen/Geometry>

#include "core/error.h"
#include "core/geometry.h"

namespace srf {

void SurfelSet::Resize(int64_t n) {
  p0.resize(3, n);
  r0_mrp.resize(3, n);
  radius.resize(n);
  colour.resize(3, n);
}

Eigen::Matrix3d SurfelSet::Frame(int64_t i) const {
  return MrpToRotation(r0_mrp.col(i)).toRotationMatrix();
}

void SurfelSet::SetFrame(int64_t i, const Eigen::Matrix3d& r0) {
  r0_mrp.col(i) = RotationToMrp(Eigen::Quaterniond(r0).normalized());
}

std::string SurfelSet::Check() const {
  const int64_t n = size();
  if (r0_mrp.cols() != n || radius.size() != n || colour.cols() != n)
    return "attribute arrays differ in length";
  for (int64_t i = 0; i < n; ++i) {
    if (!p0.col(i).allFinite() || !r0_mrp.col(i).allFinite() || !std::isfinite(radius[i]))
      return fmt::format("surfel {} has a non-finite value", i);
    if (!(radius[i] > 0))
      return fmt::format("surfel {} has radius {} (expected > 0)", i, radius[i]);
    if (r0_mrp.col(i).norm() > 1 + 1e-6)
      return fmt::format("surfel {} has |mrp| {} (expected at most 1)", i, r0_mrp.col(i).norm());
  }
  return "";
}

}  // namespace srf
