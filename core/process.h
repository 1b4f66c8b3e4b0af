#pragma once
// Running an outside program (colmap, ffmpeg): always with an argument vector, never through a
// shell, so no argument is ever interpreted. The program is looked up in PATH; its absence is a
// RuntimeError naming it and the Debian package that provides it.

#include <string>
#include <vector>

#include "core/fs.h"

namespace srf {

struct ProcessResult {
  int exit_code = -1;  // -1 when killed by a signal
  std::string output;  // stdout and stderr together (also written to log_path when given)
};

// The program's full path, or "" when it is not in PATH.
std::string FindProgram(const std::string& name);

// Runs argv[0] (looked up in PATH) with argv[1..], waits for it. Throws RuntimeError when the
// program cannot be found or started (naming `debian_package`); a non-zero exit is returned,
// not thrown.
ProcessResult RunProcess(const std::vector<std::string>& argv, const std::string& debian_package,
                         const fs::path& log_path = {});

}  // namespace srf
