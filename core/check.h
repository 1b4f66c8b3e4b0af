#pragma once
// CHECK: the first error tier. A failed CHECK is a bug in srfkit, never bad input: it prints the
// condition with file and line and aborts. Bad input throws the typed errors of core/error.h.

#include <cstdio>
#include <cstdlib>

#include <fmt/format.h>

namespace srf {
FILE* ErrorFile();  // core/log.h: stderr, or the one kept aside under --quiet
}  // namespace srf

namespace srf::internal {
[[noreturn]] inline void CheckFailed(const char* file, int line, const char* cond,
                                     const std::string& msg) {
  std::fprintf(ErrorFile(), "srf: internal error at %s:%d: CHECK(%s) failed%s%s\n", file, line,
               cond, msg.empty() ? "" : ": ", msg.c_str());
  std::fflush(ErrorFile());
  std::abort();
}
}  // namespace srf::internal

#define CHECK(cond)                                                           \
  do {                                                                        \
    if (!(cond)) ::srf::internal::CheckFailed(__FILE__, __LINE__, #cond, {}); \
  } while (0)

// CHECK_MSG(cond, "fmt {}", args...) adds a formatted explanation.
#define CHECK_MSG(cond, ...)                                                               \
  do {                                                                                     \
    if (!(cond))                                                                           \
      ::srf::internal::CheckFailed(__FILE__, __LINE__, #cond, ::fmt::format(__VA_ARGS__)); \
  } while (0)
