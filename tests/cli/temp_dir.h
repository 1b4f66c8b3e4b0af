#pragma once
// A folder of its own for one test of this process (tests run concurrently), removed at the end.

#include <unistd.h>

#include <string>

#include <fmt/format.h>

#include "core/fs.h"

namespace srf::testing {

struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& name)
      : path(fs::temp_directory_path() / fmt::format("srf_cli_{}_{}", name, ::getpid())) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
};

}  // namespace srf::testing
