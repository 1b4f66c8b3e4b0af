#pragma once
// Workloads shared by the benchmarks (srf bench suites and the Google Benchmark programs).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <utility>
#include <vector>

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

// Reorders surfels as the build stage emits them (build/surfels.cc): by their grid cell of side
// `spacing` from the lowest corner, x major, then y, then z. The Fibonacci order above puts
// consecutive surfels 137.5° apart in azimuth, which no build produces and which defeats every
// reuse between neighbouring surfels (the renderer's lamp candidate lists).
inline void OrderLikeTheBuild(double spacing, render::ImpostorSurfels* s) {
  const int64_t n = s->size();
  const Eigen::Vector3d lo = s->p0.rowwise().minCoeff();
  std::vector<std::pair<uint64_t, int64_t>> key(n);
  for (int64_t i = 0; i < n; ++i) {
    uint64_t k = 0;
    for (int d = 0; d < 3; ++d)
      k = (k << 21) | uint64_t(std::clamp(std::floor((s->p0(d, i) - lo[d]) / spacing), 0.0,
                                          double((1 << 21) - 1)));
    key[i] = {k, i};
  }
  std::sort(key.begin(), key.end());
  const render::ImpostorSurfels t = *s;
  for (int64_t i = 0; i < n; ++i) {
    s->p0.col(i) = t.p0.col(key[i].second);
    s->r0_mrp.col(i) = t.r0_mrp.col(key[i].second);
    s->radius[i] = t.radius[key[i].second];
  }
}

}  // namespace srf::bench
