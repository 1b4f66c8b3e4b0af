#pragma once
// The typed errors thrown at library boundaries (ARCHITECTURE.md section 3; CHECK is the first
// tier, for bugs).
//
//   InputError   bad input from outside: a file, a field, what was expected. Exit code 2.
//   DeviceError  a device failed or timed out; names the device. Exit code 1.
//   RuntimeError any other failure of the run itself (disk full, a program missing). Exit code 1.
//
// Every message is one line a user can act on, e.g.
//   rig.yaml:12: cameras[2].width: expected a positive integer, got "-5"

#include <stdexcept>
#include <string>

namespace srf {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
  // The process exit code a subcommand returns for this error.
  virtual int ExitCode() const { return 1; }
};

class InputError : public Error {
 public:
  // file: the path (or "<flags>"); field: the key path inside it, may be empty; line: 1-based
  // line of the field in the file, 0 when unknown.
  InputError(std::string file, std::string field, std::string expected, int line = 0);
  int ExitCode() const override { return 2; }
  const std::string& file() const { return file_; }
  const std::string& field() const { return field_; }
  int line() const { return line_; }

 private:
  std::string file_, field_;
  int line_ = 0;
};

class DeviceError : public Error {
 public:
  DeviceError(std::string device, std::string detail);
  const std::string& device() const { return device_; }
  // The message without the "device NAME: " prefix.
  const std::string& detail() const { return detail_; }

 private:
  std::string device_, detail_;
};

// A device call that did not finish in time; a DeviceError so retries can catch either.
class TimeoutError : public DeviceError {
 public:
  using DeviceError::DeviceError;
};

class RuntimeError : public Error {
 public:
  using Error::Error;
};

}  // namespace srf
