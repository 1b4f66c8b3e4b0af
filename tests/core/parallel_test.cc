#include "core/parallel.h"

#include <atomic>
#include <chrono>
#include <mutex>
#include <numeric>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>

#include <gtest/gtest.h>

namespace srf {
namespace {

TEST(Parallel, CoversRangeOnceAndIsDeterministicPerThreadCount) {
  for (int threads : {1, 2, 3, 8}) {
    SetThreadCount(threads);
    std::vector<int> hits(1001, 0);
    std::vector<double> partial(NumChunks(1001), 0.0);
    ParallelFor(1001, [&](int64_t i, int t) {
      hits[i] += 1;
      partial[t] += 1.0 / (1.0 + i);
    });
    EXPECT_TRUE(std::all_of(hits.begin(), hits.end(), [](int h) { return h == 1; }));
    std::vector<double> again(NumChunks(1001), 0.0);
    ParallelFor(1001, [&](int64_t i, int t) { again[t] += 1.0 / (1.0 + i); });
    EXPECT_EQ(partial, again);  // bitwise: chunk t always gets the same items in the same order
  }
  SetThreadCount(0);
}

TEST(Parallel, ScratchPerThreadAndExceptionsPropagate) {
  SetThreadCount(4);
  struct Scratch {
    std::vector<int> buf;
  };
  std::vector<int> sizes(100);
  ParallelForWithScratch<Scratch>(100, [&](Scratch& s, int64_t i, int) {
    s.buf.push_back(int(i));
    sizes[i] = int(s.buf.size());
  });
  EXPECT_EQ(sizes[0], 1);
  EXPECT_EQ(sizes[24], 25);  // the first chunk's scratch accumulated 25 items
  EXPECT_EQ(sizes[25], 1);   // the second chunk started a fresh one
  EXPECT_THROW(ParallelFor(100,
                           [](int64_t i, int) {
                             if (i == 57) throw std::runtime_error("boom");
                           }),
               std::runtime_error);
  SetThreadCount(0);
}

// The exception a body throws, with what the catch must see of it.
struct ItemError : std::runtime_error {
  explicit ItemError(int64_t item)
      : std::runtime_error("item " + std::to_string(item) + " failed"), item(item) {}
  int64_t item;
};

// About a microsecond of work that the optimizer keeps.
void Spin() {
  volatile double x = 1;
  for (int k = 0; k < 200; ++k) x = x * 1.0000001 + 1e-9;
}

// A body that throws at item 0 of a loop of a million items (about a second of work on one
// thread) stops the others within 64 items: far fewer than n items run, and the call
// rethrows that exception (its type, its message, its fields).
template <typename Loop>
void ExpectEarlyStop(Loop&& loop) {
  constexpr int64_t n = 1 << 20;
  std::atomic<int64_t> ran{0};
  auto item = [&](int64_t i) {
    if (i == 0) throw ItemError(i);
    Spin();
    ran.fetch_add(1, std::memory_order_relaxed);
  };
  try {
    loop(n, item);
    ADD_FAILURE() << "no exception";
  } catch (const ItemError& e) {
    EXPECT_EQ(e.item, 0);
    EXPECT_STREQ(e.what(), "item 0 failed");
  }
  EXPECT_LT(ran.load(), n / 10);
}

TEST(Parallel, ExceptionStopsTheOtherThreadsAndIsRethrown) {
  for (int threads : {2, 4}) {
    SetThreadCount(threads);
    ExpectEarlyStop([](int64_t n, auto& item) { ParallelFor(n, [&](int64_t i) { item(i); }); });
    ExpectEarlyStop(
        [](int64_t n, auto& item) { ParallelFor(n, [&](int64_t i, int) { item(i); }); });
    ExpectEarlyStop([](int64_t n, auto& item) {
      ParallelForWithScratch<int>(n, [&](int&, int64_t i, int) { item(i); });
    });
  }
  SetThreadCount(0);
}

TEST(Parallel, ChunkBodyExceptionArrivesWithItsType) {
  SetThreadCount(3);
  try {
    ParallelForChunks(300, [&](int64_t begin, int64_t, int chunk) {
      if (chunk == 1) throw ItemError(begin);
    });
    ADD_FAILURE() << "no exception";
  } catch (const ItemError& e) {
    EXPECT_EQ(e.item, 100);
    EXPECT_STREQ(e.what(), "item 100 failed");
  }
  SetThreadCount(0);
}

TEST(Parallel, ChunkRangeIsTheChunkTheBodyGets) {
  for (int threads : {1, 3, 7}) {
    SetThreadCount(threads);
    for (int64_t n : {1, 5, 7, 1000}) {
      std::vector<IndexRange> seen(size_t(NumChunks(n)));
      ParallelForChunks(n, [&](int64_t begin, int64_t end, int chunk) {
        seen[size_t(chunk)] = {begin, end};
      });
      int64_t next = 0;
      for (int c = 0; c < NumChunks(n); ++c) {
        const IndexRange r = ChunkRange(n, c);
        EXPECT_EQ(r.begin, seen[size_t(c)].begin);
        EXPECT_EQ(r.end, seen[size_t(c)].end);
        EXPECT_EQ(r.begin, next);  // contiguous, in order
        EXPECT_GE(r.end - r.begin, n / NumChunks(n));
        EXPECT_LE(r.end - r.begin, n / NumChunks(n) + 1);
        next = r.end;
      }
      EXPECT_EQ(next, n);
    }
  }
  SetThreadCount(0);
}

TEST(Parallel, ThreadCountBoundsTheThreads) {
  for (int threads : {1, 2, 3}) {
    SetThreadCount(threads);
    std::mutex mu;
    std::set<std::thread::id> ids;
    auto note = [&] {
      std::lock_guard lock(mu);
      ids.insert(std::this_thread::get_id());
    };
    ParallelFor(20000, [&](int64_t) {
      Spin();
      note();
    });
    ParallelForChunks(20000, [&](int64_t, int64_t, int) { note(); });
    EXPECT_LE(int(ids.size()), threads);
    if (threads == 1) {
      EXPECT_EQ(*ids.begin(), std::this_thread::get_id());
    }
  }
  SetThreadCount(0);
}

TEST(Parallel, NestedLoopsCoverEveryItemAndKeepTheirChunks) {
  SetThreadCount(4);
  constexpr int kOuter = 16, kInner = 1001;
  std::vector<std::vector<double>> partial(kOuter), again(kOuter);
  std::vector<int> hits(size_t(kOuter) * kInner, 0);
  for (auto* sums : {&partial, &again})
    ParallelFor(kOuter, [&](int64_t o) {
      std::vector<double>& p = (*sums)[size_t(o)];
      p.assign(size_t(NumChunks(kInner)), 0.0);
      ParallelFor(kInner, [&](int64_t i, int chunk) {
        if (sums == &partial) ++hits[size_t(o) * kInner + size_t(i)];
        p[size_t(chunk)] += 1.0 / (1.0 + double(i) + double(o));
      });
    });
  EXPECT_TRUE(std::all_of(hits.begin(), hits.end(), [](int h) { return h == 1; }));
  EXPECT_EQ(partial, again);
  SetThreadCount(0);
}

// A loop started by one thread while another thread's loop keeps every thread of its own busy
// runs anyway, on its own thread at least (capture's camera threads run loops while the merge
// runs its own): the busy loop's items wait for it, for 20 s at the most.
TEST(Parallel, ALoopOfAnotherThreadRunsWhileOneKeepsItsThreadsBusy) {
  SetThreadCount(2);
  std::atomic<bool> other_done{false}, timed_out{false};
  std::thread busy([&] {
    ParallelFor(4, [&](int64_t) {
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
      while (!other_done.load()) {
        if (std::chrono::steady_clock::now() > deadline) {
          timed_out = true;
          return;
        }
        std::this_thread::yield();
      }
    });
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // the busy loop has started
  std::vector<int> hits(1000, 0);
  std::thread other([&] {
    ParallelFor(1000, [&](int64_t i) { ++hits[size_t(i)]; });
    other_done = true;
  });
  other.join();
  busy.join();
  EXPECT_FALSE(timed_out.load());
  EXPECT_TRUE(std::all_of(hits.begin(), hits.end(), [](int h) { return h == 1; }));
  SetThreadCount(0);
}

}  // namespace
}  // namespace srf
