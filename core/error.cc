#include "core/error.h"

#include <fmt/format.h>

namespace srf {
namespace {
std::string FormatInput(const std::string& file, const std::string& field,
                        const std::string& expected, int line) {
  std::string where = file;
  if (line > 0) where += fmt::format(":{}", line);
  if (!field.empty()) where += ": " + field;
  return fmt::format("{}: {}", where, expected);
}
}  // namespace

InputError::InputError(std::string file, std::string field, std::string expected, int line)
    : Error(FormatInput(file, field, expected, line)),
      file_(std::move(file)),
      field_(std::move(field)),
      line_(line) {}

DeviceError::DeviceError(std::string device, std::string detail)
    : Error(fmt::format("device {}: {}", device, detail)),
      device_(std::move(device)),
      detail_(std::move(detail)) {}

}  // namespace srf
