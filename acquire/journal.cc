#include "acquire/journal.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <fmt/format.h>

#include "core/error.h"

namespace srf::acquire {

Journal Journal::Open(const fs::path& path) {
  const std::string text = fs::exists(path) ? ReadFile(path) : std::string();
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0)
    throw RuntimeError(fmt::format("cannot open {}: {}", path.string(), std::strerror(errno)));
  Journal j(path, fd);
  size_t pos = 0;
  int line_no = 0;
  while (pos < text.size()) {
    const size_t end = text.find('\n', pos);
    if (end == std::string::npos) break;  // an unfinished last line: not a record
    ++line_no;
    try {
      j.lines_.push_back(nlohmann::json::parse(text.substr(pos, end - pos)));
    } catch (const nlohmann::json::parse_error&) {
      throw InputError(path.string(), "", "expected one JSON object per line", line_no);
    }
    pos = end + 1;
  }
  j.size_ = int64_t(pos);
  if (pos != text.size() && ::ftruncate(fd, off_t(pos)) != 0)
    throw RuntimeError(fmt::format("cannot cut the unfinished last line of {}: {}", path.string(),
                                   std::strerror(errno)));
  return j;
}

Journal::~Journal() {
  if (fd_ >= 0) ::close(fd_);
}

Journal::Journal(Journal&& o) noexcept
    : path_(std::move(o.path_)), fd_(o.fd_), size_(o.size_), lines_(std::move(o.lines_)) {
  o.fd_ = -1;
}

void Journal::Append(const nlohmann::json& line) {
  const std::string text = line.dump() + "\n";
  size_t done = 0;
  int err = 0;
  while (done < text.size()) {
    const ssize_t n = ::pwrite(fd_, text.data() + done, text.size() - done, off_t(size_ + done));
    if (n < 0) {
      if (errno == EINTR) continue;
      err = errno;
      break;
    }
    done += size_t(n);
  }
  if (!err && ::fsync(fd_) != 0) err = errno;
  if (err) {
    [[maybe_unused]] int r = ::ftruncate(fd_, off_t(size_));
    throw RuntimeError(fmt::format("cannot append to {}: {}", path_.string(), std::strerror(err)));
  }
  size_ += int64_t(text.size());
  lines_.push_back(line);
}

const std::vector<std::string>& JournalTimingFields() {
  static const std::vector<std::string> fields = {"device_s", "wall_s", "retries"};
  return fields;
}

}  // namespace srf::acquire
