#include "scan/digest_cache.h"

#include <sys/stat.h>
#include <time.h>

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <string_view>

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

// Reads the cache as nlohmann's SAX events, straight into the entries: at 432 views the cache
// holds 55,000 files, and a DOM of it (about 40 MB) would be most of a stage's memory. Anything
// but {"files": {path: [sha256, size, inode, device, mtime_ns, ctime_ns], ...}, "format":
// "srfkit-digests", "format_version": 1} stops the parse.
class DigestCache::Reader : public nlohmann::json_sax<nlohmann::json> {
 public:
  explicit Reader(DigestCache* cache) : cache_(cache) {}
  bool Complete() const { return format_ok_ && version_ok_ && files_seen_; }

  bool null() override { return false; }
  bool boolean(bool) override { return false; }
  bool number_integer(number_integer_t v) override { return Integer(v, v < 0); }
  bool number_unsigned(number_unsigned_t v) override {
    return Integer(static_cast<int64_t>(std::min<uint64_t>(v, INT64_MAX)), false, v);
  }
  bool number_float(number_float_t, const string_t&) override { return false; }
  bool binary(binary_t&) override { return false; }
  bool string(string_t& v) override {
    if (depth_ == 1 && top_key_ == "format") {
      format_ok_ = v == "srfkit-digests";
      return true;
    }
    if (depth_ != 3 || field_ != 0 || !Sha256Digest::FromHex(v, &entry_.sha256)) return false;
    ++field_;
    return true;
  }
  bool start_object(std::size_t) override {
    if (depth_ == 1 && top_key_ == "files" && !files_seen_)
      files_seen_ = true;
    else if (depth_ != 0)
      return false;
    ++depth_;
    return true;
  }
  bool key(string_t& k) override {
    if (depth_ == 1)
      top_key_ = k;
    else if (k.size() > UINT32_MAX)
      return false;
    else
      path_ = std::move(k);
    return true;
  }
  bool end_object() override {
    --depth_;
    return true;
  }
  bool start_array(std::size_t) override {
    if (depth_ != 2) return false;
    ++depth_;
    field_ = 0;
    return true;
  }
  bool end_array() override {
    if (field_ != 6) return false;
    --depth_;
    entry_.path_at = cache_->paths_.size();
    entry_.path_size = static_cast<uint32_t>(path_.size());
    cache_->paths_ += path_;
    cache_->entries_.push_back(entry_);
    entry_ = Entry{};
    return true;
  }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override {
    return false;
  }

 private:
  // A number at its place: format_version at the top; in an entry, size, inode and device
  // (non-negative) and the two times.
  bool Integer(int64_t v, bool negative, uint64_t unsigned_value = 0) {
    if (depth_ == 1 && top_key_ == "format_version") {
      version_ok_ = !negative && v == kCacheFormatVersion;
      return true;
    }
    if (depth_ != 3 || field_ < 1 || field_ > 5) return false;
    FileStat& st = entry_.stat;
    if (field_ <= 3) {
      if (negative) return false;
      (field_ == 1 ? st.size : field_ == 2 ? st.inode : st.device) = unsigned_value;
    } else {
      if (!negative && unsigned_value > uint64_t(INT64_MAX)) return false;
      (field_ == 4 ? st.mtime_ns : st.ctime_ns) = v;
    }
    ++field_;
    return true;
  }

  DigestCache* cache_;
  int depth_ = 0, field_ = 0;
  std::string top_key_, path_;
  Entry entry_;
  bool format_ok_ = false, version_ok_ = false, files_seen_ = false;
};

DigestCache DigestCache::Load(const fs::path& scan_root) {
  DigestCache cache;
  const fs::path file = scan_root / layout::kDigestCache;
  if (!fs::exists(file)) return cache;
  std::ifstream in(file, std::ios::binary);
  Reader reader(&cache);
  bool ok = false;
  try {
    ok = in && nlohmann::json::sax_parse(in, &reader) && reader.Complete();
  } catch (const std::exception&) {  // an I/O failure inside the parse
    ok = false;
  }
  if (!ok) {  // malformed JSON, a wrong field: start afresh
    spdlog::debug(
        "{}: ignored (expected a srfkit-digests cache, version 1); every file is "
        "digested again",
        file.string());
    cache.entries_.clear();
    cache.paths_.clear();
  }
  cache.SortUnique();
  return cache;
}

std::string DigestText(const FileDigest& digest) { return digest ? digest->Hex() : "missing"; }

const DigestCache::Entry* DigestCache::Find(std::string_view path, size_t sorted) const {
  const auto end = entries_.begin() + std::ptrdiff_t(std::min(sorted, entries_.size()));
  const auto it =
      std::lower_bound(entries_.begin(), end, path,
                       [&](const Entry& e, std::string_view p) { return PathOf(e) < p; });
  return it != end && PathOf(*it) == path ? &*it : nullptr;
}

void DigestCache::SortUnique() {
  if (std::adjacent_find(entries_.begin(), entries_.end(), [&](const Entry& a, const Entry& b) {
        return PathOf(a) >= PathOf(b);
      }) == entries_.end())
    return;  // strictly increasing: what Save writes
  std::stable_sort(entries_.begin(), entries_.end(),
                   [&](const Entry& a, const Entry& b) { return PathOf(a) < PathOf(b); });
  // Of equal paths, the last read wins: keep the last of each run.
  size_t kept = 0;
  for (size_t i = 0; i < entries_.size(); ++i)
    if (i + 1 == entries_.size() || PathOf(entries_[i]) != PathOf(entries_[i + 1]))
      entries_[kept++] = entries_[i];
  entries_.resize(kept);
}

std::vector<FileDigest> DigestCache::Digest(const fs::path& scan_root,
                                            const std::vector<std::string>& relative) {
  const int64_t n = static_cast<int64_t>(relative.size());
  std::vector<FileDigest> digests(n);
  std::vector<FileStat> stats(n);
  std::vector<int64_t> to_read;
  reused_last_ = 0;
  for (int64_t i = 0; i < n; ++i) {
    if (!StatFile(scan_root / relative[i], &stats[i])) continue;  // nullopt: missing
    const Entry* e = Find(relative[i]);
    if (e && e->stat == stats[i]) {
      digests[i] = e->sha256;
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
    digests[i] = Sha256FileDigest(path);
    FileStat after;
    // Remembered only when the file did not change while it was read, and no later write in the
    // same tick could leave the same stat.
    remember[k] = StatFile(path, &after) && after == stats[i] && SafeToRemember(after, began);
  });
  // Entries changed in place, forgotten (a file that changed while it was read) or added.
  std::vector<char> forget(entries_.size(), 0);
  bool forgot = false;
  const size_t old_size = entries_.size();
  for (size_t k = 0; k < to_read.size(); ++k) {
    const int64_t i = to_read[k];
    const Entry* found = Find(relative[i], old_size);  // the tail added here is not sorted yet
    const size_t at = found ? size_t(found - entries_.data()) : old_size;
    if (remember[k]) {
      if (at < old_size) {
        entries_[at].stat = stats[i];
        entries_[at].sha256 = *digests[i];
      } else {
        entries_.push_back(
            {paths_.size(), static_cast<uint32_t>(relative[i].size()), stats[i], *digests[i]});
        paths_ += relative[i];
      }
      dirty_ = true;
    } else if (at < old_size && !forget[at]) {
      forget[at] = 1;
      forgot = dirty_ = true;
    }
  }
  if (forgot) {
    size_t w = 0;
    for (size_t r = 0; r < entries_.size(); ++r)
      if (r >= old_size || !forget[r]) entries_[w++] = entries_[r];
    entries_.resize(w);
  }
  SortUnique();
  read_last_ = static_cast<int64_t>(to_read.size());
  return digests;
}

void DigestCache::Save(const fs::path& scan_root) {
  if (!dirty_) return;
  // Entries of files that are gone (a merge's parts, an earlier render's frames) are dropped:
  // one stat per entry, only when the cache is written anyway.
  std::erase_if(entries_, [&](const Entry& entry) {
    FileStat st;
    return !StatFile(scan_root / std::string(PathOf(entry)), &st);
  });
  try {
    // The bytes of nlohmann's dump() of {"files": {...}, "format", "format_version"} (keys in
    // order, as its objects keep them), written entry by entry: no second copy of the cache.
    WriteStreamAtomic(scan_root / layout::kDigestCache, [&](std::ostream& o) {
      o << "{\"files\":{";
      bool first = true;
      for (const Entry& e : entries_) {
        o << (first ? "" : ",") << nlohmann::json(std::string(PathOf(e))).dump() << ":[\""
          << e.sha256.Hex() << "\"," << e.stat.size << ',' << e.stat.inode << ',' << e.stat.device
          << ',' << e.stat.mtime_ns << ',' << e.stat.ctime_ns << ']';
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
