#include "scan/digest_cache.h"

#include <sys/stat.h>
#include <time.h>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/parallel.h"
#include "scan/json_file.h"
#include "scan/layout.h"

namespace srf {
namespace {

constexpr int kCacheFormatVersion = 1;
constexpr int64_t kNsPerSecond = 1000000000;

int64_t CoarseNowNs() {
  // The clock the kernel stamps file times with (current_time() reads the coarse clock).
  timespec t{};
  clock_gettime(CLOCK_REALTIME_COARSE, &t);
  return static_cast<int64_t>(t.tv_sec) * kNsPerSecond + t.tv_nsec;
}

// Whether a digest read from `stat`, whose reading began at `began_ns`, may be remembered: no
// write can have happened after the reading began without changing the ctime (see the header).
bool SafeToRemember(const FileStat& stat, int64_t began_ns) {
  const bool whole_seconds = stat.ctime_ns % kNsPerSecond == 0 && stat.mtime_ns % kNsPerSecond == 0;
  const int64_t margin = whole_seconds ? 2 * kNsPerSecond : 0;
  return stat.ctime_ns + margin < began_ns;
}

bool IsHexDigest(const nlohmann::json& j) {
  if (!j.is_string()) return false;
  const auto& s = j.get_ref<const std::string&>();
  if (s.size() != 64) return false;
  for (char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

}  // namespace

bool StatFile(const fs::path& path, FileStat* out) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return false;
  out->size = static_cast<uint64_t>(st.st_size);
  out->inode = static_cast<uint64_t>(st.st_ino);
  out->device = static_cast<uint64_t>(st.st_dev);
  out->mtime_ns = static_cast<int64_t>(st.st_mtim.tv_sec) * kNsPerSecond + st.st_mtim.tv_nsec;
  out->ctime_ns = static_cast<int64_t>(st.st_ctim.tv_sec) * kNsPerSecond + st.st_ctim.tv_nsec;
  return true;
}

DigestCache DigestCache::Load(const fs::path& scan_root) {
  DigestCache cache;
  const fs::path file = scan_root / layout::kDigestCache;
  if (!fs::exists(file)) return cache;
  try {
    const nlohmann::json j = nlohmann::json::parse(ReadFile(file));
    if (!j.is_object() || j.value("format", "") != "srfkit-digests" ||
        j.value("format_version", 0) != kCacheFormatVersion || !j.contains("files") ||
        !j["files"].is_object())
      throw InputError(file.string(), "format", "expected a srfkit-digests cache, version 1");
    for (const auto& [rel, e] : j["files"].items()) {
      // [sha256, size, inode, device, mtime_ns, ctime_ns]
      if (!e.is_array() || e.size() != 6 || !IsHexDigest(e[0]))
        throw InputError(file.string(), rel,
                         "expected [sha256, size, inode, device, mtime, ctime]");
      for (int k = 1; k < 6; ++k)
        if (!e[k].is_number_integer())
          throw InputError(file.string(), rel, "expected integer stat fields");
      Entry entry;
      entry.sha256 = e[0].get<std::string>();
      entry.stat.size = e[1].get<uint64_t>();
      entry.stat.inode = e[2].get<uint64_t>();
      entry.stat.device = e[3].get<uint64_t>();
      entry.stat.mtime_ns = e[4].get<int64_t>();
      entry.stat.ctime_ns = e[5].get<int64_t>();
      cache.entries_[rel] = std::move(entry);
    }
  } catch (const std::exception& e) {  // malformed JSON, a wrong field: start afresh
    spdlog::debug("{}: ignored ({}); every file is digested again", file.string(), e.what());
    cache.entries_.clear();
  }
  return cache;
}

std::vector<std::string> DigestCache::Digest(const fs::path& scan_root,
                                             const std::vector<std::string>& relative) {
  const int64_t n = static_cast<int64_t>(relative.size());
  std::vector<std::string> digests(n);
  std::vector<FileStat> stats(n);
  std::vector<int64_t> to_read;
  reused_last_ = 0;
  for (int64_t i = 0; i < n; ++i) {
    if (!StatFile(scan_root / relative[i], &stats[i])) {
      digests[i] = "missing";
      continue;
    }
    const auto it = entries_.find(relative[i]);
    if (it != entries_.end() && it->second.stat == stats[i]) {
      digests[i] = it->second.sha256;
      ++reused_last_;
    } else {
      to_read.push_back(i);
    }
  }
  std::vector<char> remember(to_read.size(), 0);
  ParallelFor(static_cast<int64_t>(to_read.size()), [&](int64_t k) {
    const int64_t i = to_read[k];
    const fs::path path = scan_root / relative[i];
    const int64_t began = CoarseNowNs();
    digests[i] = Sha256File(path);
    FileStat after;
    // Remembered only when the file did not change while it was read, and no later write in the
    // same tick could leave the same stat.
    remember[k] = StatFile(path, &after) && after == stats[i] && SafeToRemember(after, began);
  });
  for (size_t k = 0; k < to_read.size(); ++k) {
    const int64_t i = to_read[k];
    if (remember[k]) {
      entries_[relative[i]] = Entry{stats[i], digests[i]};
      dirty_ = true;
    } else if (entries_.erase(relative[i]) > 0) {
      dirty_ = true;
    }
  }
  read_last_ = static_cast<int64_t>(to_read.size());
  return digests;
}

void DigestCache::Save(const fs::path& scan_root) {
  if (!dirty_) return;
  try {
    // The bytes of nlohmann's dump() of {"files": {...}, "format", "format_version"} (keys in
    // order, as its objects keep them), written entry by entry: no second copy of the cache.
    WriteStreamAtomic(scan_root / layout::kDigestCache, [&](std::ostream& o) {
      o << "{\"files\":{";
      bool first = true;
      for (const auto& [rel, e] : entries_) {
        o << (first ? "" : ",") << nlohmann::json(rel).dump() << ":[\"" << e.sha256 << "\","
          << e.stat.size << ',' << e.stat.inode << ',' << e.stat.device << ',' << e.stat.mtime_ns
          << ',' << e.stat.ctime_ns << ']';
        first = false;
      }
      o << "},\"format\":\"srfkit-digests\",\"format_version\":" << kCacheFormatVersion << "}\n";
    });
    dirty_ = false;
  } catch (const std::exception& e) {
    spdlog::warn("{}: not saved ({}); the next run digests these files again",
                 (scan_root / layout::kDigestCache).string(), e.what());
  }
}

}  // namespace srf
