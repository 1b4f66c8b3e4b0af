// The local impostor parameterization (render/impostor.h) at the doll's scale: 530k surfels on a
// closed surface, one frame's warp stack (the paper's Fig. 13 wave, a twist and a lifted arm),
// surfels per second (wall clock; the CPU column is the calling thread's). Arguments: surfel
// count, threads (0 = all).
//   out/bench/srf_render_bench --benchmark_filter=Impostor
// ULR blending (render/ulr.h) on the doll rig (432 views, 60 lamps per view), queries per second,
// the k-d tree search against the brute-force scan side by side.
//   out/bench/srf_render_bench --benchmark_filter=Ulr
// One whole doll-scale frame (bench/render_fixtures.h) per iteration, for profiling: the figures
// and the baseline comparisons are `srf bench --suite render --doll true`.
//   out/bench/srf_render_bench --benchmark_filter=DollFrame

#include <time.h>
#include <unistd.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "bench/fixtures.h"
#include "bench/render_fixtures.h"
#include "core/geometry.h"
#include "core/parallel.h"
#include "core/rig.h"
#include "render/frame_renderer.h"
#include "render/impostor.h"
#include "render/splat.h"
#include "render/ulr.h"

namespace {

// Fibonacci sphere of radius 0.15 m: roughly the doll's surface area for 530k surfels.
srf::render::ImpostorSurfels Surfels(int n) {
  return srf::bench::FibonacciSphereSurfels(n, 0.15, Eigen::Vector3d(0, 0, 0.15));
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

// ---- ULR ----

struct UlrQueries {
  srf::Rig rig = srf::LoadRig(srf::fs::path(SRF_SOURCE_DIR) / "configs/rigs/sim-doll.yaml");
  srf::render::ViewSet views = srf::render::ViewSet::FromRig(rig);
  srf::render::LampSet lamps = srf::render::LampSet::FromRig(rig, views.ObjectCentre());
  std::vector<Eigen::Vector3d> p0, dir;
  std::vector<int> view;
  UlrQueries() {
    // Points on the doll-sized sphere of Surfels() about the object centre.
    std::mt19937_64 rng(1);
    std::normal_distribution<double> g;
    std::uniform_int_distribution<int> vd(0, views.size() - 1);
    for (int i = 0; i < 4096; ++i) {
      const Eigen::Vector3d n = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
      p0.push_back(views.ObjectCentre() + 0.15 * n);
      // The renderer shades only surfels that face the camera (the depth pass), so the mapped
      // view direction lies in the hemisphere of the normal.
      Eigen::Vector3d d = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
      dir.push_back(d.dot(n) < 0 ? Eigen::Vector3d(-d) : d);
      view.push_back(vd(rng));
    }
  }
};

const UlrQueries& Queries() {
  static const UlrQueries q;
  return q;
}

// A stand-in for the depth-map test: a view sees p0 when p0 faces it (p0 on a sphere about the
// centre, so about half the views), at the cost of one dot product.
struct FacingVisibility {
  const srf::render::ViewSet* views;
  Eigen::Vector3d p0, normal;
  bool operator()(int i, bool) const { return normal.dot(views->view(i).centre_in_acq - p0) > 0; }
};

// Arguments: k, visibility (0: every view sees every point; 1: FacingVisibility).
template <bool kIndexed>
void BM_UlrViews(benchmark::State& state) {
  const UlrQueries& q = Queries();
  const int k = int(state.range(0));
  const bool facing = state.range(1) != 0;
  srf::render::BlendList out;
  srf::render::BlendStats stats;
  size_t i = 0;
  for (auto _ : state) {
    const FacingVisibility vis{&q.views, q.p0[i],
                               facing ? Eigen::Vector3d((q.p0[i] - q.views.ObjectCentre()) / 0.15)
                                      : Eigen::Vector3d::Zero()};
    // A zero normal makes FacingVisibility false for all: AllVisible stands in for it then.
    if constexpr (kIndexed) {
      if (facing) {
        q.views.Blend(q.p0[i], q.dir[i], k, vis, &out, &stats, 1e-3);
      } else {
        q.views.Blend(q.p0[i], q.dir[i], k, srf::render::AllVisible{}, &out, &stats, 1e-3);
      }
    } else {
      if (facing) {
        q.views.BlendBruteForce(q.p0[i], q.dir[i], k, vis, &out, &stats, 1e-3);
      } else {
        q.views.BlendBruteForce(q.p0[i], q.dir[i], k, srf::render::AllVisible{}, &out, &stats,
                                1e-3);
      }
    }
    benchmark::DoNotOptimize(out.entries.data());
    i = (i + 1) % q.p0.size();
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["exhaustive"] = double(stats.exhaustive) / double(stats.queries);
  state.counters["fallbacks"] = double(stats.queries - stats.regular) / double(stats.queries);
}
BENCHMARK(BM_UlrViews<false>)->Name("BM_UlrViews/brute")->ArgsProduct({{4, 8}, {0, 1}});
BENCHMARK(BM_UlrViews<true>)->Name("BM_UlrViews/indexed")->ArgsProduct({{4, 8}, {0, 1}});

template <bool kIndexed>
void BM_UlrLamps(benchmark::State& state) {
  const UlrQueries& q = Queries();
  const int k = int(state.range(0));
  srf::render::BlendList out;
  srf::render::BlendStats stats;
  size_t i = 0;
  for (auto _ : state) {
    if constexpr (kIndexed) {
      q.lamps.Blend(q.view[i], q.dir[i], k, &out, &stats);
    } else {
      q.lamps.BlendBruteForce(q.view[i], q.dir[i], k, &out, &stats);
    }
    benchmark::DoNotOptimize(out.entries.data());
    i = (i + 1) % q.dir.size();
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["exhaustive"] = double(stats.exhaustive) / double(stats.queries);
}
BENCHMARK(BM_UlrLamps<false>)->Name("BM_UlrLamps/brute")->Arg(3)->Arg(6);
BENCHMARK(BM_UlrLamps<true>)->Name("BM_UlrLamps/indexed")->Arg(3)->Arg(6);

// The angle of the ULR penalties: std::atan2 against ulr_detail::Atan2NonNegative, on the
// (|a × b|, a · b) pairs of unit directions at random angles.
template <bool kOurs>
void BM_Atan2(benchmark::State& state) {
  constexpr int kPairs = 4096;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<double> y(kPairs), x(kPairs);
  for (int i = 0; i < kPairs; ++i) {
    const Eigen::Vector3d a = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    const Eigen::Vector3d b = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    y[i] = a.cross(b).norm();
    x[i] = a.dot(b);
  }
  double sum = 0;
  for (auto _ : state) {
    for (int i = 0; i < kPairs; ++i)
      sum += kOurs ? srf::render::ulr_detail::Atan2NonNegative(y[i], x[i]) : std::atan2(y[i], x[i]);
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(state.iterations() * kPairs);
}
BENCHMARK(BM_Atan2<false>)->Name("BM_Atan2/std");
BENCHMARK(BM_Atan2<true>)->Name("BM_Atan2/ulr");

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

// The doll-scale frame of `srf bench --suite render --doll`, rendered again each iteration by a
// fresh renderer (nothing reused between frames). Arguments: preset (0 fast, 1 balanced, 2 best),
// surfel count, surfels per shading batch (0: the preset's).
void BM_DollFrame(benchmark::State& state) {
  const srf::fs::path file =
      srf::fs::temp_directory_path() / fmt::format("srf_render_bench_frame_{}.srfr", ::getpid());
  srf::render::RenderScene scene = srf::bench::DollScaleScene(int(state.range(1)), file);
  const srf::render::FrameSpec frame = srf::bench::DollScaleFrame();
  srf::render::RenderOptions options;
  srf::render::RenderOptions::FromPreset(srf::render::kRenderPresetNames[state.range(0)].value,
                                         &options);
  if (state.range(2) > 0) options.batch_surfels = int(state.range(2));
  srf::Image image;
  srf::render::FrameStats stats;
  // CPU seconds of all threads per frame: on a shared machine the wall time depends on the load.
  auto cpu_seconds = [] {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
  };
  double cpu = 0;
  for (auto _ : state) {
    const double c0 = cpu_seconds();
    srf::render::FrameRenderer renderer(scene, options);
    stats = renderer.Render(frame, &image);
    benchmark::DoNotOptimize(image.data.data());
    cpu += cpu_seconds() - c0;
  }
  state.counters["cpu_s"] = cpu / double(state.iterations());
  state.counters["queries_s"] = stats.seconds_queries;
  state.counters["shading_s"] = stats.seconds_shading;
  state.counters["splat_s"] = stats.seconds_splat;
  state.counters["impostor_s"] = stats.seconds_impostor;
  state.counters["visibility_s"] = stats.seconds_visibility;
  state.counters["ops"] = double(stats.shading.ops);
  state.counters["view_queries"] = double(stats.view_blend.queries);
  state.counters["lamp_queries"] = double(stats.lamp_blend.queries);
  state.counters["decodes"] = double(stats.shading.decodes);
  scene.reflectance.reset();
  srf::fs::remove(file);
}
BENCHMARK(BM_DollFrame)
    ->Args({1, 530000, 0})
    ->Args({1, 100000, 0})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// The same frame rendered again and again by one renderer, as frames of an animation are (its
// buffers and lamp cells kept; the frame marked as moved, so nothing is reused). Arguments:
// preset, surfel count.
void BM_DollAnimationFrame(benchmark::State& state) {
  const srf::fs::path file =
      srf::fs::temp_directory_path() / fmt::format("srf_render_bench_anim_{}.srfr", ::getpid());
  srf::render::RenderScene scene = srf::bench::DollScaleScene(int(state.range(1)), file);
  const srf::render::FrameSpec frame = srf::bench::DollScaleFrame();
  srf::render::RenderOptions options;
  srf::render::RenderOptions::FromPreset(srf::render::kRenderPresetNames[state.range(0)].value,
                                         &options);
  srf::render::FrameRenderer renderer(scene, options);
  srf::Image image;
  srf::render::FrameStats stats = renderer.Render(frame, &image);
  for (auto _ : state) {
    stats = renderer.Render(frame, &image);
    benchmark::DoNotOptimize(image.data.data());
  }
  state.counters["queries_s"] = stats.seconds_queries;
  state.counters["shading_s"] = stats.seconds_shading;
  state.counters["splat_s"] = stats.seconds_splat;
  state.counters["impostor_s"] = stats.seconds_impostor;
  state.counters["visibility_s"] = stats.seconds_visibility;
  scene.reflectance.reset();
  srf::fs::remove(file);
}
BENCHMARK(BM_DollAnimationFrame)->Args({1, 530000})->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
