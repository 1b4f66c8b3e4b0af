#pragma once
// The parallel loops of the project, run by oneTBB on at most ThreadCount() threads. The body
// says which partition a loop gets:
//
//   ParallelFor(n, [&](int64_t i) { out[i] = f(in[i]); });
//     Independent items, work stealing: any thread runs any item, so the body must not depend on
//     which one does (it writes out[i], or files of its own; nothing it shares with other items).
//
//   ParallelFor(n, [&](int64_t i, int chunk) { partial[chunk] += g(i); });
//   ParallelForWithScratch<Buffers>(n, [&](Buffers& s, int64_t i, int chunk) { ... });
//   ParallelForChunks(n, [&](int64_t begin, int64_t end, int chunk) { ... });
//     A static partition: [0, n) is cut into NumChunks(n) contiguous chunks (ChunkRange), chunk c
//     always gets the same items in the same order, so any per-chunk reduction is identical from
//     run to run for a given thread count. The chunk index is not a thread's: one thread may run
//     two chunks one after the other. Scratch is made once per chunk, never in the loop body.
//
// An exception thrown by a body stops the loop: the other threads stop within 64 items
// (kItemsPerStopCheck; ParallelForChunks, whose body is a whole chunk: at their next chunk) and the
// call rethrows the first exception, with its own type. No thread is started per call: TBB's worker
// threads serve every loop, and the thread that calls a loop always runs it too, whatever other
// threads' loops keep the workers busy. A loop inside another loop's body runs on that loop's
// threads; while it waits it runs only its own items, never its caller's. SetThreadCount is not to
// be called while a loop runs.

#include <atomic>
#include <cstdint>
#include <memory>
#include <type_traits>

namespace srf {

// Threads used by the loops; 0 (the default) means all hardware threads. Set from --threads.
void SetThreadCount(int threads);
int ThreadCount();

// Number of chunks used for n items: min(ThreadCount(), n), at least 1.
int NumChunks(int64_t n);

// Items [begin, end) of a loop.
struct IndexRange {
  int64_t begin = 0, end = 0;
};

// Chunk `chunk` (0 <= chunk < NumChunks(n)) of the static partition of [0, n):
// [n chunk / C, n (chunk + 1) / C) with C = NumChunks(n); chunk sizes differ by one at most.
IndexRange ChunkRange(int64_t n, int chunk);

namespace detail {

inline IndexRange ChunkOf(int64_t n, int chunks, int chunk) {
  return {n * chunk / chunks, n * (chunk + 1) / chunks};
}

// A borrowed range body (begin, end, chunk), called on the loop's threads; its callable outlives
// the loop.
class RangeRef {
 public:
  template <typename F>
  explicit RangeRef(F& f)
      : callable_(std::addressof(f)), call_([](void* c, int64_t begin, int64_t end, int chunk) {
          (*static_cast<F*>(c))(begin, end, chunk);
        }) {}
  void operator()(int64_t begin, int64_t end, int chunk) const {
    call_(callable_, begin, end, chunk);
  }

 private:
  void* callable_;
  void (*call_)(void*, int64_t, int64_t, int);
};

// range(ChunkOf(n, chunks, c), c) for every chunk c, one task per chunk (static partition).
// A range that throws sets *stop; chunks not started by then are skipped.
void RunChunks(int64_t n, int chunks, RangeRef range, std::atomic<bool>* stop);
// range(begin, end, -1) over subranges that cover [0, n) once, split by work stealing.
void RunStealing(int64_t n, RangeRef range, std::atomic<bool>* stop);

// Items run between two looks at the stop flag. A look before every item made a loop of trivial
// items several times slower (bench/parallel_bench.cc: BM_LoopTiny, BM_LoopReduction); one look
// per 64 items costs next to nothing and still stops a loop long before its end.
inline constexpr int64_t kItemsPerStopCheck = 64;

// The loop over a range's items, which stops within kItemsPerStopCheck items once another range
// has thrown.
template <typename Item>
void Items(int64_t begin, int64_t end, const std::atomic<bool>& stop, Item&& item) {
  for (int64_t b = begin; b < end && !stop.load(std::memory_order_relaxed);
       b += kItemsPerStopCheck) {
    const int64_t e = end - b < kItemsPerStopCheck ? end : b + kItemsPerStopCheck;
    for (int64_t i = b; i < e; ++i) item(i);
  }
}

// range over the chunks of [0, n): on the calling thread when there is one chunk.
template <typename Range>
void Chunked(int64_t n, std::atomic<bool>* stop, Range& range) {
  if (n <= 0) return;
  const int chunks = NumChunks(n);
  if (chunks == 1)
    range(int64_t(0), n, 0);
  else
    RunChunks(n, chunks, RangeRef(range), stop);
}

}  // namespace detail

template <typename Body>
void ParallelForChunks(int64_t n, Body&& body /* (int64_t begin, int64_t end, int chunk) */) {
  std::atomic<bool> stop{false};
  detail::Chunked(n, &stop, body);
}

// body(i) (work stealing) or body(i, chunk) (static partition), as the header describes.
template <typename Body>
void ParallelFor(int64_t n, Body&& body) {
  constexpr bool kByChunk = std::is_invocable_v<Body&, int64_t, int>;
  static_assert(kByChunk || std::is_invocable_v<Body&, int64_t>,
                "ParallelFor's body takes (int64_t i) or (int64_t i, int chunk)");
  std::atomic<bool> stop{false};
  if constexpr (kByChunk) {
    auto range = [&](int64_t begin, int64_t end, int chunk) {
      detail::Items(begin, end, stop, [&](int64_t i) { body(i, chunk); });
    };
    detail::Chunked(n, &stop, range);
  } else {
    auto range = [&](int64_t begin, int64_t end, int) { detail::Items(begin, end, stop, body); };
    if (n <= 0) return;
    if (n == 1 || ThreadCount() == 1)
      range(0, n, 0);
    else
      detail::RunStealing(n, detail::RangeRef(range), &stop);
  }
}

template <typename Scratch, typename Body>
void ParallelForWithScratch(int64_t n, Body&& body /* (Scratch&, int64_t i, int chunk) */) {
  std::atomic<bool> stop{false};
  auto range = [&](int64_t begin, int64_t end, int chunk) {
    Scratch scratch{};
    detail::Items(begin, end, stop, [&](int64_t i) { body(scratch, i, chunk); });
  };
  detail::Chunked(n, &stop, range);
}

}  // namespace srf
