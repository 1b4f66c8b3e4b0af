#pragma once
// Shared by the libFuzzer targets (tests/fuzz/README.md): the input as a file for parsers that
// take a path, and the one rule every target checks. A parser of outside input may reject what
// it is given only with an srf::Error (InputError: file, field, expectation); any other
// exception, a crash, a read out of bounds (AddressSanitizer), undefined behaviour
// (UndefinedBehaviorSanitizer) or a leak is a finding.

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>
#include <string_view>

#include "core/error.h"

namespace srf::fuzz {

// A file holding `bytes`, in /dev/shm when present (memory, no disk wear), named by the process
// id so parallel fuzzing jobs do not collide; removed by the destructor.
class InputFile {
 public:
  InputFile(const uint8_t* data, size_t size, const std::string& suffix) {
    const std::filesystem::path dir =
        std::filesystem::exists("/dev/shm") ? "/dev/shm" : std::filesystem::temp_directory_path();
    path_ = dir / ("srf-fuzz-" + std::to_string(getpid()) + suffix);
    FILE* f = std::fopen(path_.c_str(), "wb");
    if (f == nullptr) std::abort();
    if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
    std::fclose(f);
  }
  ~InputFile() { std::filesystem::remove(path_); }
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

inline std::string_view AsText(const uint8_t* data, size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

// Runs f; an srf::Error is the accepted way to reject input, anything else escapes and is
// reported by libFuzzer as a crash.
template <typename F>
void Parse(F&& f) {
  try {
    f();
  } catch (const srf::Error&) {
  }
}

}  // namespace srf::fuzz
