#pragma once
// Progress of long work. On a terminal: one redrawn line
//   hdr merge [#########.........] 412/1000  37.5/s  0:15 left
// Otherwise (a log file, CI): a plain line every `interval_s` seconds and one at the end.
// Silent under --quiet. Advance() is thread-safe and cheap (one atomic add; drawing is throttled).

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <mutex>
#include <string>

namespace srf {

class Progress {
 public:
  Progress(std::string label, int64_t total, double interval_s = 5.0);
  ~Progress();
  void Advance(int64_t n = 1);
  // Sets a short note shown after the counts (the current table step, say).
  void SetNote(std::string note);
  void Finish();
  int64_t done() const { return done_; }

  // Overrides for tests: write to `out` as if it were (not) a terminal.
  static void SetOutputForTesting(FILE* out, bool is_terminal);

 private:
  void Draw(bool final);
  std::string label_, note_;
  int64_t total_;
  double interval_s_;
  std::atomic<int64_t> done_{0};
  double start_;
  std::atomic<double> last_draw_;
  std::mutex mu_;
  bool finished_ = false;
};

}  // namespace srf
