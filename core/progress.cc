#include "core/progress.h"

#include <unistd.h>

#include <chrono>

#include <fmt/format.h>

#include "core/log.h"

namespace srf {
namespace {

FILE* g_out = nullptr;
int g_terminal = -1;  // -1: ask isatty

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

FILE* Out() { return g_out ? g_out : stderr; }
bool IsTerminal() { return g_terminal >= 0 ? g_terminal == 1 : ::isatty(fileno(Out())) == 1; }

std::string Clock(double s) {
  if (!(s >= 0) || s > 1e7) return "?";
  const int64_t t = int64_t(s + 0.5);
  if (t >= 3600) return fmt::format("{}:{:02}:{:02}", t / 3600, (t / 60) % 60, t % 60);
  return fmt::format("{}:{:02}", t / 60, t % 60);
}

}  // namespace

void Progress::SetOutputForTesting(FILE* out, bool is_terminal) {
  g_out = out;
  g_terminal = out ? (is_terminal ? 1 : 0) : -1;
}

Progress::Progress(std::string label, int64_t total, double interval_s)
    : label_(std::move(label)),
      total_(total),
      interval_s_(interval_s),
      start_(Now()),
      last_draw_(start_) {}

Progress::~Progress() { Finish(); }

void Progress::Advance(int64_t n) {
  done_ += n;
  const double now = Now();
  const double gap = IsTerminal() ? 0.1 : interval_s_;
  if (now - last_draw_ < gap) return;
  std::unique_lock lock(mu_, std::try_to_lock);
  if (!lock.owns_lock() || finished_ || now - last_draw_ < gap) return;
  last_draw_ = now;
  Draw(false);
}

void Progress::SetNote(std::string note) {
  std::lock_guard lock(mu_);
  note_ = std::move(note);
}

void Progress::Finish() {
  std::lock_guard lock(mu_);
  if (finished_) return;
  finished_ = true;
  Draw(true);
}

void Progress::Draw(bool final) {
  if (IsQuiet()) return;
  const double elapsed = Now() - start_;
  const int64_t done = done_;
  const double rate = elapsed > 0 ? done / elapsed : 0;
  const double left = rate > 0 ? (total_ - done) / rate : -1;
  std::string counts = total_ > 0 ? fmt::format("{}/{}", done, total_) : fmt::format("{}", done);
  std::string tail = final ? fmt::format("{:.1f}/s  {} total", rate, Clock(elapsed))
                           : fmt::format("{:.1f}/s  {} left", rate, Clock(left));
  if (!note_.empty()) tail += "  " + note_;
  if (IsTerminal()) {
    const int width = 24;
    const int fill = total_ > 0 ? int(width * std::min<double>(1.0, double(done) / total_)) : 0;
    fmt::print(Out(), "\r{} [{}{}] {}  {}\x1b[K{}", label_, std::string(fill, '#'),
               std::string(width - fill, '.'), counts, tail, final ? "\n" : "");
  } else {
    fmt::print(Out(), "srf: {}: {} {}{}\n", label_, counts, tail, final ? " (done)" : "");
  }
  std::fflush(Out());
}

}  // namespace srf
