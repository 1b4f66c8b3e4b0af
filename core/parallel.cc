#include "core/parallel.h"

#include <algorithm>

namespace srf {
namespace {
std::atomic<int> g_threads{0};
}

void SetThreadCount(int threads) { g_threads = std::max(0, threads); }

int ThreadCount() {
  const int t = g_threads;
  if (t > 0) return t;
  return std::max(1u, std::thread::hardware_concurrency());
}

int NumChunks(int64_t n) { return int(std::max<int64_t>(1, std::min<int64_t>(ThreadCount(), n))); }

}  // namespace srf
