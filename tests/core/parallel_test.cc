#include "core/parallel.h"

#include <numeric>
#include <stdexcept>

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

}  // namespace
}  // namespace srf
