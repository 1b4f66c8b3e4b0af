#pragma once
// Logging through spdlog, one format for the whole program ("srf: level: message" on stderr).
//   verbosity: -1 quiet (errors only), 0 normal (info), 1 debug, 2 trace.

#include <cstdio>

#include <spdlog/spdlog.h>

namespace srf {

void InitLogging(int verbosity);
// True when --quiet was given: progress bars and info lines stay silent.
bool IsQuiet();

// --quiet's "errors only" for the whole process: points stdout and stderr at /dev/null, so that
// nothing a command, a library (Ceres, OpenCV) or a child program prints reaches the terminal,
// and keeps the original stderr aside for errors (ErrorFile). Call before InitLogging.
void SilenceAllButErrors();
// Where errors go: stderr, or after SilenceAllButErrors the stderr the program started with.
FILE* ErrorFile();

}  // namespace srf
