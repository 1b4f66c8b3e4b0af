// Core kernels against their library baselines, side by side in one process:
// our templated projection against cv::projectPoints on the same points.

#include <random>

#include <benchmark/benchmark.h>
#include <opencv2/calib3d.hpp>

#include "core/camera.h"
#include "core/geometry.h"

namespace {

srf::CameraIntrinsics Cam() {
  srf::CameraIntrinsics c;
  c.width = 1360;
  c.height = 1032;
  c.params = {1510, 1498, 679, 517, -0.21, 0.083, 0.0011, -0.0007, -0.012};
  return c;
}

std::vector<cv::Point3d> Points(int n) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  std::vector<cv::Point3d> p;
  for (int i = 0; i < n; ++i) p.emplace_back(u(rng), u(rng), 1.5 + u(rng));
  return p;
}

void BM_ProjectSrf(benchmark::State& state) {
  const auto cam = Cam();
  const auto pts = Points(int(state.range(0)));
  std::vector<Eigen::Vector2d> uv(pts.size());
  for (auto _ : state) {
    for (size_t i = 0; i < pts.size(); ++i) cam.Project({pts[i].x, pts[i].y, pts[i].z}, &uv[i]);
    benchmark::DoNotOptimize(uv.data());
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_ProjectSrf)->Arg(100000);

void BM_ProjectOpenCv(benchmark::State& state) {
  const auto cam = Cam();
  const auto pts = Points(int(state.range(0)));
  const cv::Matx33d K(cam.params[0], 0, cam.params[2], 0, cam.params[1], cam.params[3], 0, 0, 1);
  const std::vector<double> dist(cam.params.begin() + 4, cam.params.end());
  std::vector<cv::Point2d> uv;
  for (auto _ : state) {
    cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, dist, uv);
    benchmark::DoNotOptimize(uv.data());
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_ProjectOpenCv)->Arg(100000);

void BM_MrpRoundTrip(benchmark::State& state) {
  std::mt19937 rng(2);
  std::normal_distribution<double> g;
  std::vector<Eigen::Quaterniond> q(4096);
  for (auto& x : q) x = Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
  for (auto _ : state) {
    double s = 0;
    for (const auto& x : q) s += srf::MrpToRotation(srf::RotationToMrp(x)).w();
    benchmark::DoNotOptimize(s);
  }
  state.SetItemsProcessed(state.iterations() * q.size());
}
BENCHMARK(BM_MrpRoundTrip);

}  // namespace
