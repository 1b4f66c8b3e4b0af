#pragma once
// Standard deviations taken from ceres::Covariance, made the same on every run.
//
// Ceres orders the covariance's parameter blocks by their addresses
// (CovarianceImpl::ComputeCovarianceSparsity sorts them by pointer), so the dense SVD's rounding,
// and with it the last digits of a variance, change from run to run with the heap's layout (two
// runs of one binary on one scan differed in the 16th digit of calib/report.json's
// position_sigma_m). Nine significant digits are far more than such an estimate supports, and
// they make the reports of two runs byte-identical.

#include <cmath>
#include <string>

#include <fmt/format.h>

namespace srf::calibrate {

inline double ReproducibleSigma(double sigma) {
  if (sigma == 0 || !std::isfinite(sigma)) return sigma;
  return std::stod(fmt::format("{:.8e}", sigma));  // 9 significant digits
}

}  // namespace srf::calibrate
