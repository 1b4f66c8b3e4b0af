// The local impostor parameterization (render/impostor.h) at the doll's scale: 530k surfels on a
// closed surface, one frame's warp stack (the paper's Fig. 13 wave, a twist and a lifted arm),
// surfels per second (wall clock; the CPU column is the calling thread's). Arguments: surfel
// count, threads (0 = all).
//   out/bench/srf_render_bench --benchmark_filter=Impostor

#include <cmath>
#include <numbers>

#include <benchmark/benchmark.h>

#include "core/geometry.h"
#include "core/parallel.h"
#include "render/impostor.h"
#include "render/splat.h"

namespace {

// Fibonacci sphere of radius 0.15 m: roughly the doll's surface area for 530k surfels.
srf::render::ImpostorSurfels Surfels(int n) {
  srf::render::ImpostorSurfels s;
  s.p0.resize(3, n);
  s.r0_mrp.resize(3, n);
  s.radius.setConstant(n, 0.15 * std::sqrt(4 * std::numbers::pi / n));
  const double golden = std::numbers::pi * (3 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1 - 2 * (i + 0.5) / n, r = std::sqrt(1 - z * z);
    const Eigen::Vector3d normal(r * std::cos(golden * i), r * std::sin(golden * i), z);
    Eigen::Vector3d u, v;
    srf::TangentFrame(normal, &u, &v);
    s.p0.col(i) = 0.15 * normal + Eigen::Vector3d(0, 0, 0.15);
    s.r0_mrp.col(i) = srf::RotationToMrp(srf::FrameToRotation(u, v, normal));
  }
  return s;
}

srf::Warp DollWarp() {
  srf::SinusoidalWarp wave;
  wave.amplitude_m = 0.015;  // 5% of the height
  wave.wavelength_m = 0.12;
  srf::TwistWarp twist;
  twist.rate_rad_per_m = 2.0;
  srf::SkinningWarp skin;
  srf::Bone torso, arm;
  torso.length_m = 0.3;
  torso.falloff_m = 0.05;
  arm.acq_from_bone = srf::Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitY())),
      Eigen::Vector3d(0.05, 0, 0.25));
  arm.object_from_bone = arm.acq_from_bone;
  arm.object_from_bone.rotation =
      Eigen::Quaterniond(Eigen::AngleAxisd(-1.0, Eigen::Vector3d::UnitY())) *
      arm.acq_from_bone.rotation;
  arm.length_m = 0.15;
  arm.falloff_m = 0.05;
  skin.bones = {torso, arm};
  return srf::Warp({wave, twist, skin});
}

void BM_ImpostorFrames(benchmark::State& state) {
  const auto surfels = Surfels(int(state.range(0)));
  const srf::Warp warp = DollWarp();
  srf::SetThreadCount(int(state.range(1)));
  srf::render::ImpostorFrames frames;
  // Warm-up: the first call touches the output pages (about 90 MB).
  srf::render::ImpostorStats stats = srf::render::ComputeImpostorFrames(warp, surfels, {}, &frames);
  for (auto _ : state) {
    stats = srf::render::ComputeImpostorFrames(warp, surfels, {}, &frames);
    benchmark::DoNotOptimize(frames.acq_from_object.data());
  }
  srf::SetThreadCount(0);
  state.SetItemsProcessed(state.iterations() * state.range(0));
  state.counters["fallbacks"] = double(stats.surfels - stats.regular);
}
BENCHMARK(BM_ImpostorFrames)
    ->Args({530000, 1})
    ->Args({530000, 2})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// The same with the identity warp: the cost of the frame construction alone.
void BM_ImpostorFramesIdentity(benchmark::State& state) {
  const auto surfels = Surfels(int(state.range(0)));
  srf::SetThreadCount(int(state.range(1)));
  srf::render::ImpostorFrames frames;
  srf::render::ComputeImpostorFrames(srf::Warp(), surfels, {}, &frames);
  for (auto _ : state) {
    srf::render::ComputeImpostorFrames(srf::Warp(), surfels, {}, &frames);
    benchmark::DoNotOptimize(frames.acq_from_object.data());
  }
  srf::SetThreadCount(0);
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_ImpostorFramesIdentity)
    ->Args({530000, 1})
    ->Args({530000, 2})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// EWA splatting (render/splat.h) of a closed Fibonacci sphere, radius 0.15 m at 0.5 m, filling a
// 512×512 image (projected radius 189 px; splats about 1.4 px across on the front). Splats per
// second. Arguments: surfel count, threads (0 = all), cull back faces.
//   out/bench/srf_render_bench --benchmark_filter=Splat
void BM_Splat(benchmark::State& state) {
  const int n = int(state.range(0));
  Eigen::Matrix3Xd p(3, n), u(3, n), v(3, n);
  Eigen::Matrix3Xf color(3, n);
  const double golden = std::numbers::pi * (3 - std::sqrt(5.0));
  const double r = 0.15 * std::sqrt(4 * std::numbers::pi / n);
  for (int i = 0; i < n; ++i) {
    const double z = 1 - 2 * (i + 0.5) / n, s = std::sqrt(1 - z * z);
    const Eigen::Vector3d normal(s * std::cos(golden * i), s * std::sin(golden * i), z);
    Eigen::Vector3d tu, tv;
    srf::TangentFrame(normal, &tu, &tv);
    p.col(i) = 0.15 * normal + Eigen::Vector3d(0, 0, 0.5);
    u.col(i) = r * tu;
    v.col(i) = r * tv;
    color.col(i) = (0.5 * (normal.array() + 1)).cast<float>();
  }
  const auto camera = srf::CameraIntrinsics::Pinhole(512, 512, 600, 600, 255.5, 255.5);
  srf::render::SplatOptions options;
  options.cull_backfaces = state.range(2) != 0;
  srf::SetThreadCount(int(state.range(1)));
  srf::render::SplatImages images;
  srf::render::SplatStats stats =
      srf::render::Splat({&p, &u, &v, &color}, camera, {}, options, &images);
  for (auto _ : state) {
    stats = srf::render::Splat({&p, &u, &v, &color}, camera, {}, options, &images);
    benchmark::DoNotOptimize(images.color.data.data());
  }
  srf::SetThreadCount(0);
  state.SetItemsProcessed(state.iterations() * n);
  state.counters["splatted"] = double(stats.splatted);
  state.counters["covered_px"] = double(stats.covered_pixels);
}
BENCHMARK(BM_Splat)
    ->Args({500000, 1, 0})
    ->Args({500000, 2, 0})
    ->Args({500000, 2, 1})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

}  // namespace
