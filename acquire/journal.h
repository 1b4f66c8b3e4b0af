#pragma once
// The capture journal (SCAN/journal.jsonl, docs/FORMATS.md): one JSON object per line, appended
// with a single write and fsynced after the unit's files are in place, so after a crash, a kill
// or a power cut every line present describes a unit whose files are complete. A last line
// without its newline (a power cut inside the write) is not a record: Open cuts it off.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/fs.h"

namespace srf::acquire {

class Journal {
 public:
  // Opens (creating when absent) the journal for appending and reads the complete lines; a line
  // that is not JSON is an InputError naming the file and line.
  static Journal Open(const fs::path& path);
  ~Journal();
  Journal(Journal&& other) noexcept;
  Journal(const Journal&) = delete;
  Journal& operator=(const Journal&) = delete;

  const std::vector<nlohmann::json>& lines() const { return lines_; }
  // Appends one line and fsyncs. On failure (disk full) the file is cut back to its previous
  // length, so it never ends in half a line, and RuntimeError is thrown.
  void Append(const nlohmann::json& line);

 private:
  Journal(fs::path path, int fd) : path_(std::move(path)), fd_(fd) {}
  fs::path path_;
  int fd_ = -1;
  int64_t size_ = 0;
  std::vector<nlohmann::json> lines_;
};

// Fields of a journal line that depend on when and how fast the capture ran (and on the faults it
// met: retries); everything else in
// a line is the same for an interrupted-and-resumed capture as for an uninterrupted one.
const std::vector<std::string>& JournalTimingFields();

}  // namespace srf::acquire
