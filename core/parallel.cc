#include "core/parallel.h"

#include <pthread.h>

#include <algorithm>
#include <mutex>
#include <thread>

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/partitioner.h>
#include <oneapi/tbb/task_arena.h>
#include <oneapi/tbb/task_group.h>

namespace srf {
namespace {

std::atomic<int> g_threads{0};

// The stack of a thread started without attributes, which the loops' threads had before they
// were TBB's (whose own default is 4 MiB).
size_t DefaultThreadStack() {
  pthread_attr_t attr;
  size_t bytes = 0;
  if (pthread_attr_init(&attr) != 0) return 0;
  pthread_attr_getstacksize(&attr, &bytes);
  pthread_attr_destroy(&attr);
  return bytes;
}

// What TBB is told once for all arenas: the worker threads' stack, and a worker pool large
// enough for the largest thread count asked for. TBB's pool has default_concurrency() threads; a
// larger count raises it, so that --threads above the hardware threads still gets its threads. A
// smaller count never lowers it: other users of TBB in the process (Embree's builders) keep
// their default.
class Controls {
 public:
  void Prepare(int threads) {
    std::lock_guard lock(mu_);
    if (!stack_) {
      const size_t bytes = DefaultThreadStack();
      if (bytes > 0)
        stack_ =
            std::make_unique<tbb::global_control>(tbb::global_control::thread_stack_size, bytes);
    }
    if (threads > tbb::info::default_concurrency() && threads > raised_) {
      parallelism_.reset();  // of two controls of one setting the smallest would apply
      parallelism_ = std::make_unique<tbb::global_control>(
          tbb::global_control::max_allowed_parallelism, size_t(threads));
      raised_ = threads;
    }
  }

 private:
  std::mutex mu_;
  std::unique_ptr<tbb::global_control> stack_, parallelism_;
  int raised_ = 0;
};

Controls& GlobalControls() {
  static auto* controls = new Controls;  // never destroyed: a thread may start a loop at exit
  return *controls;
}

// Each thread that starts a loop has an arena of its own, of ThreadCount() threads, which it
// joins for the loop: its loop always runs at least on itself, as a loop that started its own
// threads did, however many other threads run loops (capture's camera, merge and simulated
// camera threads do at once). Sharing one arena, a caller would wait for a free slot or behind
// other loops' tasks. The workers are TBB's pool, shared by all arenas.
struct ThreadArena {
  int threads = 0;
  std::unique_ptr<tbb::task_arena> arena;
};
thread_local ThreadArena t_arena;
// Above 0 while this thread runs a range of a loop: a loop started there is nested, and runs in
// the arena the thread is in.
thread_local int t_depth = 0;

// Runs f in the loop's arena. Isolated: while f waits for its tasks, this thread runs only f's,
// never a task of a loop it is nested in (whose per-chunk state it is in the middle of using).
template <typename F>
void InArena(F&& f) {
  if (t_depth > 0) {
    tbb::this_task_arena::isolate(f);
    return;
  }
  const int threads = ThreadCount();
  if (!t_arena.arena || t_arena.threads != threads) {
    GlobalControls().Prepare(threads);
    t_arena.arena = std::make_unique<tbb::task_arena>(threads);
    t_arena.threads = threads;
  }
  t_arena.arena->execute([&] { tbb::this_task_arena::isolate(f); });
}

// A range that throws stops the loop's other ranges (at their next look at the stop flag).
void Guarded(const detail::RangeRef& range, int64_t begin, int64_t end, int chunk,
             std::atomic<bool>* stop) {
  struct Depth {
    Depth() { ++t_depth; }
    ~Depth() { --t_depth; }
    Depth(const Depth&) = delete;
    Depth& operator=(const Depth&) = delete;
  } depth;
  try {
    range(begin, end, chunk);
  } catch (...) {
    stop->store(true, std::memory_order_relaxed);
    throw;  // TBB keeps the first exception of the loop and rethrows it from parallel_for
  }
}

}  // namespace

void SetThreadCount(int threads) { g_threads = std::max(0, threads); }

int ThreadCount() {
  const int t = g_threads;
  if (t > 0) return t;
  return std::max(1u, std::thread::hardware_concurrency());
}

int NumChunks(int64_t n) { return int(std::max<int64_t>(1, std::min<int64_t>(ThreadCount(), n))); }

IndexRange ChunkRange(int64_t n, int chunk) { return detail::ChunkOf(n, NumChunks(n), chunk); }

namespace detail {

// Each loop has a context of its own (isolated): an exception cancels that loop only, never the
// loop it is nested in nor one nested in it, which runs to its end as a serial call would.
void RunChunks(int64_t n, int chunks, RangeRef range, std::atomic<bool>* stop) {
  InArena([&] {
    tbb::task_group_context context(tbb::task_group_context::isolated);
    tbb::parallel_for(
        tbb::blocked_range<int>(0, chunks, 1),
        [&](const tbb::blocked_range<int>& r) {
          for (int c = r.begin(); c < r.end(); ++c) {
            if (stop->load(std::memory_order_relaxed)) return;
            const IndexRange items = ChunkOf(n, chunks, c);
            Guarded(range, items.begin, items.end, c, stop);
          }
        },
        tbb::static_partitioner(), context);
  });
}

void RunStealing(int64_t n, RangeRef range, std::atomic<bool>* stop) {
  InArena([&] {
    tbb::task_group_context context(tbb::task_group_context::isolated);
    tbb::parallel_for(
        tbb::blocked_range<int64_t>(0, n, 1),
        [&](const tbb::blocked_range<int64_t>& r) {
          if (stop->load(std::memory_order_relaxed)) return;
          Guarded(range, r.begin(), r.end(), -1, stop);
        },
        tbb::auto_partitioner(), context);
  });
}

}  // namespace detail
}  // namespace srf
