// The parallel loops of core/parallel.h (oneTBB) against the loop they replaced (below, kept as
// the reference: threads started on every call, [0, n) cut into ThreadCount() fixed chunks),
// side by side on the shapes of the project's loops, at 2 threads and at all hardware threads:
//
//   tiny:      2^20 items of a multiply-add (impostor frames, direction maps, keying samples)
//   calls:     1000 items of a multiply-add, one call per iteration (a loop per view or batch)
//   uneven:    16 items whose cost grows with the index (views of different sizes, files)
//   rows:      1032 image rows, the object's rows 30 times dearer than the backdrop's (tracer)
//   reduction: 2^20 items summed per chunk (static partition only: the result must not change)
//
// Each shape runs with `old` (the reference), `old_stopping` (the reference made to stop at the
// next item after an exception, as the header promises), `static` (ParallelFor(n, body(i,
// chunk))) and, where the body allows it, `stealing` (ParallelFor(n, body(i))). Run:
// out/bench/srf_micro_bench
// --benchmark_filter=BM_Loop --benchmark_out=FILE.json (make bench writes
// out/bench-results.json).

#include <atomic>
#include <cmath>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

#include <benchmark/benchmark.h>

#include "core/parallel.h"

namespace {

// The loop core/parallel.h had before oneTBB: chunk t on a thread started for the call.
namespace reference {

template <typename Body>
void ParallelForChunks(int64_t n, Body&& body) {
  if (n <= 0) return;
  const int chunks = srf::NumChunks(n);
  if (chunks == 1) {
    body(int64_t(0), n, 0);
    return;
  }
  std::exception_ptr error;
  std::mutex error_mu;
  std::vector<std::thread> threads;
  threads.reserve(chunks - 1);
  auto run = [&](int t) {
    const int64_t begin = n * t / chunks, end = n * (t + 1) / chunks;
    try {
      body(begin, end, t);
    } catch (...) {
      std::lock_guard lock(error_mu);
      if (!error) error = std::current_exception();
    }
  };
  for (int t = 1; t < chunks; ++t) threads.emplace_back(run, t);
  run(0);
  for (auto& th : threads) th.join();
  if (error) std::rethrow_exception(error);
}

template <typename Body>
void ParallelFor(int64_t n, Body&& body) {
  ParallelForChunks(n, [&](int64_t begin, int64_t end, int t) {
    for (int64_t i = begin; i < end; ++i) body(i, t);
  });
}

// The same loop made to keep the header's promise, as core/parallel.h keeps it: once a body
// throws, the other chunks stop at their next item.
template <typename Body>
void ParallelForStopping(int64_t n, Body&& body) {
  std::atomic<bool> stop{false};
  ParallelForChunks(n, [&](int64_t begin, int64_t end, int t) {
    try {
      for (int64_t i = begin; i < end && !stop.load(std::memory_order_relaxed); ++i) body(i, t);
    } catch (...) {
      stop = true;
      throw;
    }
  });
}

}  // namespace reference

enum class Loop { kOld, kOldStopping, kStatic, kStealing };

// body(i, chunk) through the loop under test.
template <typename Body>
void Run(Loop loop, int64_t n, Body&& body) {
  switch (loop) {
    case Loop::kOld:
      reference::ParallelFor(n, body);
      break;
    case Loop::kOldStopping:
      reference::ParallelForStopping(n, body);
      break;
    case Loop::kStatic:
      srf::ParallelFor(n, [&](int64_t i, int chunk) { body(i, chunk); });
      break;
    case Loop::kStealing:
      srf::ParallelFor(n, [&](int64_t i) { body(i, 0); });
      break;
  }
}

// Work the optimizer keeps, about units * 4 ns.
double Work(int64_t units, double seed) {
  double x = seed;
  for (int64_t k = 0; k < units; ++k) x = std::sqrt(x * x + 1e-3);
  return x;
}

void Threads(benchmark::internal::Benchmark* b) {
  b->Arg(2);
  const int all = int(std::thread::hardware_concurrency());
  if (all > 2) b->Arg(all);
}

// Sets the thread count for one benchmark and restores the default after it.
struct ThreadScope {
  explicit ThreadScope(const benchmark::State& state) { srf::SetThreadCount(int(state.range(0))); }
  ~ThreadScope() { srf::SetThreadCount(0); }
};

// out[i] = 2 in[i] + 1 over n items.
void Map(benchmark::State& state, Loop loop, int64_t n) {
  const ThreadScope threads(state);
  std::vector<double> in(static_cast<size_t>(n), 1.5), out(static_cast<size_t>(n));
  for (auto _ : state) {
    Run(loop, n, [&](int64_t i, int) { out[size_t(i)] = 2.0 * in[size_t(i)] + 1.0; });
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * n);
}

void BM_LoopTiny(benchmark::State& state, Loop loop) { Map(state, loop, 1 << 20); }
void BM_LoopCalls(benchmark::State& state, Loop loop) { Map(state, loop, 1000); }

void BM_LoopUneven(benchmark::State& state, Loop loop) {
  const ThreadScope threads(state);
  constexpr int64_t n = 16;
  std::vector<double> out(n);
  for (auto _ : state) {
    Run(loop, n, [&](int64_t i, int) { out[size_t(i)] = Work(20000 * (i + 1), double(i)); });
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * n);
}

void BM_LoopRows(benchmark::State& state, Loop loop) {
  const ThreadScope threads(state);
  constexpr int64_t rows = 1032;
  std::vector<double> out(rows);
  for (auto _ : state) {
    Run(loop, rows, [&](int64_t y, int) {
      const bool object = y > rows / 3 && y < 2 * rows / 3;
      out[size_t(y)] = Work(object ? 3000 : 100, double(y));
    });
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * rows);
}

void BM_LoopReduction(benchmark::State& state, Loop loop) {
  const ThreadScope threads(state);
  constexpr int64_t n = 1 << 20;
  std::vector<double> in(n, 1.5);
  std::vector<double> partial;
  for (auto _ : state) {
    partial.assign(size_t(srf::NumChunks(n)), 0.0);
    Run(loop, n, [&](int64_t i, int chunk) { partial[size_t(chunk)] += in[size_t(i)]; });
    benchmark::DoNotOptimize(partial.data());
  }
  state.SetItemsProcessed(state.iterations() * n);
}

#define SRF_LOOP_BENCH(shape, loop, kind) \
  BENCHMARK_CAPTURE(shape, loop, kind)->Apply(Threads)->UseRealTime()->MeasureProcessCPUTime()

SRF_LOOP_BENCH(BM_LoopTiny, old, Loop::kOld);
SRF_LOOP_BENCH(BM_LoopTiny, old_stopping, Loop::kOldStopping);
SRF_LOOP_BENCH(BM_LoopTiny, static, Loop::kStatic);
SRF_LOOP_BENCH(BM_LoopTiny, stealing, Loop::kStealing);
SRF_LOOP_BENCH(BM_LoopCalls, old, Loop::kOld);
SRF_LOOP_BENCH(BM_LoopCalls, old_stopping, Loop::kOldStopping);
SRF_LOOP_BENCH(BM_LoopCalls, static, Loop::kStatic);
SRF_LOOP_BENCH(BM_LoopCalls, stealing, Loop::kStealing);
SRF_LOOP_BENCH(BM_LoopUneven, old, Loop::kOld);
SRF_LOOP_BENCH(BM_LoopUneven, old_stopping, Loop::kOldStopping);
SRF_LOOP_BENCH(BM_LoopUneven, static, Loop::kStatic);
SRF_LOOP_BENCH(BM_LoopUneven, stealing, Loop::kStealing);
SRF_LOOP_BENCH(BM_LoopRows, old, Loop::kOld);
SRF_LOOP_BENCH(BM_LoopRows, old_stopping, Loop::kOldStopping);
SRF_LOOP_BENCH(BM_LoopRows, static, Loop::kStatic);
SRF_LOOP_BENCH(BM_LoopRows, stealing, Loop::kStealing);
SRF_LOOP_BENCH(BM_LoopReduction, old, Loop::kOld);
SRF_LOOP_BENCH(BM_LoopReduction, old_stopping, Loop::kOldStopping);
SRF_LOOP_BENCH(BM_LoopReduction, static, Loop::kStatic);

}  // namespace
