#pragma once
// Runs the srf program of this build as a user would: its exit code and everything it printed.

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

#include <fmt/format.h>

namespace srf::testing {

struct SrfResult {
  int code;
  std::string out;
};

inline SrfResult Srf(const std::string& args) {
  const std::string cmd = fmt::format("{}/cli/srf {} 2>&1", SRF_BINARY_DIR, args);
  FILE* p = ::popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  const int status = ::pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

}  // namespace srf::testing
