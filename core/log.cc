#include "core/log.h"

#include <atomic>

#include <spdlog/sinks/stdout_color_sinks.h>

namespace srf {
namespace {
std::atomic<bool> g_quiet{false};
}

void InitLogging(int verbosity) {
  g_quiet = verbosity < 0;
  auto logger = spdlog::stderr_color_mt("srf");
  logger->set_pattern("srf: %^%l%$: %v");
  logger->set_level(verbosity < 0    ? spdlog::level::err
                    : verbosity == 0 ? spdlog::level::info
                    : verbosity == 1 ? spdlog::level::debug
                                     : spdlog::level::trace);
  spdlog::set_default_logger(logger);
}

bool IsQuiet() { return g_quiet; }

}  // namespace srf
