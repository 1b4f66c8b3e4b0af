// The capture's kernels against their library baseline, side by side in one process: MergeHdr
// against OpenCV's MergeDebevec on the same 8-bit bracket and response, at the small rig's and
// the doll's image sizes, and one adaptive-bracket pass over a doll-sized 12-bit frame.
// Run: out/bench/srf_acquire_bench
//
// The allocator is kept warm for every kernel alike: glibc maps each allocation above its mmap
// threshold afresh and unmaps it when freed, so a function that allocates image-sized temporaries
// on every call pays a page fault per 4 KiB page each time. OpenCV's MergeDebevec at 1360x1032
// (about ten 16.8 MB temporaries a call) took 84,747 faults in 1.4 s and ran 16x slower than with
// the memory reused, while a capture process reuses its heap (glibc raises the threshold after
// its first frees; `srf bench --suite acquire` measures there). The figures are the kernels', not
// the first touch of fresh pages.

#include <malloc.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <random>

#include <benchmark/benchmark.h>
#include <opencv2/photo.hpp>

#include "acquire/bracket.h"
#include "acquire/hdr.h"

namespace {

[[maybe_unused]] const bool kWarmAllocator = [] {
  // 32 MiB is glibc's largest mmap threshold on 64 bits; the trim threshold keeps freed heap.
  const bool ok =
      mallopt(M_MMAP_THRESHOLD, 32 << 20) == 1 && mallopt(M_TRIM_THRESHOLD, 1 << 30) == 1;
  if (!ok) std::fprintf(stderr, "srf_acquire_bench: mallopt failed; the allocator is cold\n");
  benchmark::AddCustomContext("allocator",
                              ok ? "warm (mmap threshold 32 MiB, trim 1 GiB)" : "cold");
  return ok;
}();

using srf::acquire::Bracket;

// A gamma-like 8-bit camera over a scene of four decades of radiance, four exposures.
struct Workload {
  Bracket bracket;
  std::vector<float> times;
  srf::acquire::ResponseCurve response;
  cv::Mat cv_response;
};

const Workload& Get(int width, int height) {
  static std::map<std::pair<int, int>, Workload> cache;
  auto [it, fresh] = cache.try_emplace({width, height});
  Workload& w = it->second;
  if (!fresh) return w;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  cv::Mat radiance(height, width, CV_64FC3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const double base = std::pow(10.0, 4.0 * x / (width - 1) - 2.0) * (0.7 + 0.3 * u(rng));
      radiance.at<cv::Vec3d>(y, x) = {base * 0.6, base * 0.8, base};
    }
  for (double t : {0.001, 0.004, 0.016, 0.064}) {
    cv::Mat m(height, width, CV_8UC3);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x)
        for (int c = 0; c < 3; ++c) {
          const double v =
              255 * std::pow(std::min(1.0, radiance.at<cv::Vec3d>(y, x)[c] * t), 1 / 2.2) +
              2 * (u(rng) - 0.5);
          m.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uint8_t>(v);
        }
    w.bracket.images.push_back(m);
    w.bracket.exposure_s.push_back(t);
    w.times.push_back(float(t));
  }
  srf::acquire::HdrOptions o;
  o.saturation_level = 255;
  w.response = srf::acquire::RecoverResponse({w.bracket}, o);
  cv::createCalibrateDebevec()->process(w.bracket.images, w.cv_response, w.times);
  return w;
}

void BM_MergeHdr(benchmark::State& state) {
  const Workload& w = Get(int(state.range(0)), int(state.range(1)));
  for (auto _ : state) benchmark::DoNotOptimize(srf::acquire::MergeHdr(w.bracket, w.response));
  state.SetItemsProcessed(state.iterations() * state.range(0) * state.range(1));
}
BENCHMARK(BM_MergeHdr)->Args({256, 256})->Args({1360, 1032})->UseRealTime();

void BM_MergeDebevec(benchmark::State& state) {
  const Workload& w = Get(int(state.range(0)), int(state.range(1)));
  auto merge = cv::createMergeDebevec();
  cv::Mat hdr;
  for (auto _ : state) merge->process(w.bracket.images, hdr, w.times, w.cv_response);
  state.SetItemsProcessed(state.iterations() * state.range(0) * state.range(1));
}
BENCHMARK(BM_MergeDebevec)->Args({256, 256})->Args({1360, 1032})->UseRealTime();

// The adaptive bracket's second frame at the doll's size (1360x1032 RGB, 12 bits) over a
// scene of smooth gradients: the pass that decides the next exposure.
void BM_AdaptiveAdd(benchmark::State& state) {
  const auto r = srf::acquire::ResponseCurve::Linear(4096, 3, 100, 4095);
  std::vector<cv::Mat> frames;
  for (double t : {1.0, 4.0}) {
    cv::Mat m(1032, 1360, CV_16UC3);
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x)
        for (int c = 0; c < 3; ++c)
          m.at<cv::Vec<uint16_t, 3>>(y, x)[c] = cv::saturate_cast<uint16_t>(
              100 + t * 4000 * std::pow(10.0, -3.0 * (x + y) / (m.cols + m.rows)) * (1 + 0.2 * c));
    frames.push_back(m);
  }
  srf::acquire::AdaptiveLimits lim;
  for (auto _ : state) {
    state.PauseTiming();
    srf::acquire::AdaptiveBracket b(r, lim);
    b.Add(frames[0], 1e-3);
    state.ResumeTiming();
    benchmark::DoNotOptimize(b.Add(frames[1], 4e-3));
  }
  state.SetItemsProcessed(state.iterations() * 1360 * 1032);
}
BENCHMARK(BM_AdaptiveAdd)->UseRealTime();

}  // namespace
