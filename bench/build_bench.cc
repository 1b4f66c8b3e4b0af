// The build stage's PCA compression and the reflectance decoder, on the synthetic sphere of the
// tests (128 x 128 pixels, 32 lamps, 8 x 8 blocks, 1% target).
// Run: out/bench/srf_build_bench --benchmark_out=build_bench.json
//
// Compression is counted in stored blocks per second. Decoding follows the renderer's sorted
// shading operations (render/shading.h): many pixels of one block under one lamp combination, then
// the next block; counted in pixel lookups per second.

#include <random>

#include <benchmark/benchmark.h>

#include "build/pca.h"
#include "core/parallel.h"
#include "scan/reflectance_file.h"
#include "tests/build/synthetic_reflectance.h"

namespace {

using srf::build::testing::MakeSphereView;
using srf::build::testing::SyntheticView;

constexpr int kSide = 128, kLamps = 32;

const SyntheticView& Input() {
  static const SyntheticView v = MakeSphereView(kSide, kSide, kLamps, 0);
  return v;
}

const srf::ReflectanceFile& File() {
  static const srf::ReflectanceFile* file = [] {
    const srf::fs::path p = srf::fs::temp_directory_path() / "srf_build_bench.srfr";
    srf::WriteReflectanceFile(
        p, {srf::build::CompressView(Input().lamps, Input().mask, srf::build::PcaOptions{})});
    return new srf::ReflectanceFile(p);
  }();
  return *file;
}

void BM_Compress(benchmark::State& state) {
  srf::SetThreadCount(int(state.range(0)));
  srf::build::PcaViewStats stats;
  for (auto _ : state) {
    auto v =
        srf::build::CompressView(Input().lamps, Input().mask, srf::build::PcaOptions{}, &stats);
    benchmark::DoNotOptimize(v.halves.data());
  }
  srf::SetThreadCount(0);
  state.counters["blocks/s"] = benchmark::Counter(
      double(stats.stored_blocks) * double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["ratio"] = stats.Ratio();
  state.counters["psnr_db"] = stats.Psnr();
}
BENCHMARK(BM_Compress)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// Lamp combinations of the renderer's ULR over lamps: a few lamps with weights.
std::vector<std::vector<srf::LampWeight>> Combinations(int count, int lamps_each) {
  std::mt19937 rng(1);
  std::uniform_int_distribution<int> lamp(0, kLamps - 1);
  std::uniform_real_distribution<float> w(0.f, 1.f);
  std::vector<std::vector<srf::LampWeight>> out(count);
  for (auto& c : out)
    for (int i = 0; i < lamps_each; ++i) c.push_back({lamp(rng), w(rng)});
  return out;
}

// Fold once per block, then every pixel of the block: the sorted-operations pattern.
void BM_LookupFoldedPerBlock(benchmark::State& state) {
  const auto& view = File().View(0);
  const auto combos = Combinations(64, int(state.range(0)));
  double a[srf::kMaxLamps];
  int64_t lookups = 0;
  size_t next = 0;
  for (auto _ : state) {
    for (int by = 0; by < view.blocks_y(); ++by)
      for (int bx = 0; bx < view.blocks_x(); ++bx) {
        const int32_t slot = view.Slot(bx, by);
        if (slot < 0) continue;
        const auto block = view.Block(slot);
        const auto& w = combos[next++ % combos.size()];
        const double mf = srf::FoldWeights(block, w, a);
        for (int p = 0; p < 64; ++p) {
          float rgb[3];
          srf::EvalPixel(block, mf, a, p, rgb);
          benchmark::DoNotOptimize(rgb);
        }
        lookups += 64;
      }
  }
  state.counters["lookups/s"] = benchmark::Counter(double(lookups), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_LookupFoldedPerBlock)->Arg(1)->Arg(4)->Arg(16);

// Lookup() per pixel (weights folded on every call), same order.
void BM_LookupPerPixel(benchmark::State& state) {
  const auto& view = File().View(0);
  const auto combos = Combinations(64, int(state.range(0)));
  int64_t lookups = 0;
  size_t next = 0;
  for (auto _ : state) {
    for (int by = 0; by < view.blocks_y(); ++by)
      for (int bx = 0; bx < view.blocks_x(); ++bx) {
        if (view.Slot(bx, by) < 0) continue;
        const auto& w = combos[next++ % combos.size()];
        for (int py = 0; py < 8; ++py)
          for (int px = 0; px < 8; ++px) {
            float rgb[3];
            view.Lookup(bx * 8 + px, by * 8 + py, w, rgb);
            benchmark::DoNotOptimize(rgb);
          }
        lookups += 64;
      }
  }
  state.counters["lookups/s"] = benchmark::Counter(double(lookups), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_LookupPerPixel)->Arg(1)->Arg(4)->Arg(16);

// A verified open of a one-view file: header, table and the chunk's CRC and structure.
void BM_OpenAndVerify(benchmark::State& state) {
  File();
  const srf::fs::path p = srf::fs::temp_directory_path() / "srf_build_bench.srfr";
  for (auto _ : state) {
    srf::ReflectanceFile f(p);
    benchmark::DoNotOptimize(&f.View(0));
  }
}
BENCHMARK(BM_OpenAndVerify)->Unit(benchmark::kMicrosecond);

}  // namespace
