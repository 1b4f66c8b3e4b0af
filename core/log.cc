#include "core/log.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>

#include <spdlog/sinks/ansicolor_sink.h>

namespace srf {
namespace {
std::atomic<bool> g_quiet{false};
std::atomic<FILE*> g_errors{nullptr};
}  // namespace

void InitLogging(int verbosity) {
  g_quiet = verbosity < 0;
  auto sink = std::make_shared<spdlog::sinks::ansicolor_sink<spdlog::details::console_mutex>>(
      ErrorFile(), spdlog::color_mode::automatic);
  auto logger = std::make_shared<spdlog::logger>("srf", sink);
  logger->set_pattern("srf: %^%l%$: %v");
  logger->set_level(verbosity < 0    ? spdlog::level::err
                    : verbosity == 0 ? spdlog::level::info
                    : verbosity == 1 ? spdlog::level::debug
                                     : spdlog::level::trace);
  spdlog::set_default_logger(logger);
}

bool IsQuiet() { return g_quiet; }

void SilenceAllButErrors() {
  if (g_errors) return;
  std::fflush(stdout);
  std::fflush(stderr);
  const int kept = ::dup(STDERR_FILENO);
  const int null = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
  if (kept < 0 || null < 0) return;    // no descriptors left: stay as loud as before
  ::fcntl(kept, F_SETFD, FD_CLOEXEC);  // a child program's errors reach us through its pipe
  FILE* errors = ::fdopen(kept, "w");
  if (errors == nullptr) return;
  std::setvbuf(errors, nullptr, _IONBF, 0);
  ::dup2(null, STDOUT_FILENO);
  ::dup2(null, STDERR_FILENO);
  ::close(null);
  g_errors = errors;
}

FILE* ErrorFile() {
  FILE* f = g_errors;
  return f ? f : stderr;
}

}  // namespace srf
