#pragma once
// Logging through spdlog, one format for the whole program ("srf: level: message" on stderr).
//   verbosity: -1 quiet (errors only), 0 normal (info), 1 debug, 2 trace.

#include <spdlog/spdlog.h>

namespace srf {

void InitLogging(int verbosity);
// True when --quiet was given: progress bars and info lines stay silent.
bool IsQuiet();

}  // namespace srf
