#pragma once
// Workloads shared by the benchmarks (srf bench suites and the Google Benchmark programs).

#include <cmath>
#include <numbers>

#include "core/geometry.h"
#include "render/impostor.h"

namespace srf::bench {

// n surfels on a Fibonacci sphere of the given radius about centre, each with its tangent
// frame stored as MRP and a radius that closes the surface. A sphere of 0.15 m has about the
// doll's surface area at 530k surfels.
inline render::ImpostorSurfels FibonacciSphereSurfels(int n, double radius,
                                                      const Eigen::Vector3d& centre) {
  render::ImpostorSurfels s;
  s.p0.resize(3, n);
  s.r0_mrp.resize(3, n);
  s.radius.setConstant(n, radius * std::sqrt(4 * std::numbers::pi / n));
  const double golden = std::numbers::pi * (3 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1 - 2 * (i + 0.5) / n, r = std::sqrt(1 - z * z);
    const Eigen::Vector3d normal(r * std::cos(golden * i), r * std::sin(golden * i), z);
    Eigen::Vector3d u, v;
    TangentFrame(normal, &u, &v);
    s.p0.col(i) = radius * normal + centre;
    s.r0_mrp.col(i) = RotationToMrp(FrameToRotation(u, v, normal));
  }
  return s;
}

}  // namespace srf::bench
