#pragma once
// The one parallel loop of the project. Work [0, n) is cut into as many contiguous chunks as there
// are threads, chunk t always goes to thread t, so any per-thread reduction is identical from run
// to run for a given thread count. Scratch is made once per thread, never in
// the loop body.
//
//   ParallelFor(n, [&](int64_t i, int thread) { out[i] = f(in[i]); });
//   ParallelForWithScratch<Buffers>(n, [&](Buffers& s, int64_t i, int thread) { ... });
//
// An exception thrown by a body stops the other threads at their next item and is rethrown.

#include <atomic>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace srf {

// Threads used by ParallelFor; 0 (the default) means all hardware threads. Set from --threads.
void SetThreadCount(int threads);
int ThreadCount();

// Number of chunks used for n items: min(ThreadCount(), n), at least 1.
int NumChunks(int64_t n);

template <typename Body>
void ParallelForChunks(int64_t n, Body&& body /* (int64_t begin, int64_t end, int thread) */) {
  if (n <= 0) return;
  const int chunks = NumChunks(n);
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
void ParallelFor(int64_t n, Body&& body /* (int64_t i, int thread) */) {
  ParallelForChunks(n, [&](int64_t begin, int64_t end, int t) {
    for (int64_t i = begin; i < end; ++i) body(i, t);
  });
}

template <typename Scratch, typename Body>
void ParallelForWithScratch(int64_t n, Body&& body /* (Scratch&, int64_t i, int thread) */) {
  ParallelForChunks(n, [&](int64_t begin, int64_t end, int t) {
    Scratch scratch{};
    for (int64_t i = begin; i < end; ++i) body(scratch, i, t);
  });
}

}  // namespace srf
