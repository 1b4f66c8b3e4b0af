#pragma once
// The SHA-256 of a scan's files, remembered by what stat(2) says of each file, so that a stage
// that is up to date knows it without reading gigabytes again (git's index does the same).
//
//   DigestCache cache = DigestCache::Load(scan_root);     // empty when absent or unreadable
//   std::vector<FileDigest> digests = cache.Digest(scan_root, {"hdr/cam0/...exr", ...});
//   cache.Save(scan_root);                                // only when something was added
//
// A remembered digest is used again only while the file's size, inode, device, modification time
// and status-change time (ctime, which no program can set back) are those it had when it was
// read. Any write changes the ctime, so a flipped byte is digested again even where the mtime was
// put back. A digest is remembered only when the file's ctime is older than the moment its
// reading began (git's "racily clean" rule): a write during or after the read, in the same clock
// tick, would otherwise leave the same stat. Where a file system keeps whole seconds only, the
// ctime must be two seconds older. `srf verify` never uses the cache.
//
// The cache is SCAN/.digests.json (layout::kDigestCache); it is not part of any stage's record
// and not in scan.json: deleting it costs one full digest. A malformed cache is ignored.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/fs.h"

namespace srf {

struct FileStat {
  uint64_t size = 0, inode = 0, device = 0;
  int64_t mtime_ns = 0, ctime_ns = 0;
  bool operator==(const FileStat& o) const {
    return size == o.size && inode == o.inode && device == o.device && mtime_ns == o.mtime_ns &&
           ctime_ns == o.ctime_ns;
  }
};

// stat(2) of a regular file; false when it is missing or not a regular file.
bool StatFile(const fs::path& path, FileStat* out);

// A file's SHA-256, or nullopt for a path with no regular file; as a record writes it, the hex
// digits or "missing" (DigestText).
using FileDigest = std::optional<Sha256Digest>;
std::string DigestText(const FileDigest& digest);

class DigestCache {
 public:
  static DigestCache Load(const fs::path& scan_root);

  // The SHA-256 of each file (paths relative to scan_root, regular files), nullopt for a path
  // with none; files not remembered are read on the program's threads.
  std::vector<FileDigest> Digest(const fs::path& scan_root,
                                 const std::vector<std::string>& relative);
  // Writes the cache atomically when Digest added or changed an entry, without the entries of
  // files that no longer exist; a failure to write is only a warning (the cache saves time, it
  // holds no result).
  void Save(const fs::path& scan_root);

  // How many digests the last Digest call read from disk, and how many it took from the cache.
  int64_t read_last() const { return read_last_; }
  int64_t reused_last() const { return reused_last_; }

 private:
  // One remembered file, sorted by path; the paths are one pool (paths_), so that a cache of
  // 55,000 files at 432 views holds about 110 bytes a file.
  struct Entry {
    uint64_t path_at = 0;
    uint32_t path_size = 0;
    FileStat stat;
    Sha256Digest sha256;
  };
  class Reader;  // Load's SAX handler (digest_cache.cc)
  std::string_view PathOf(const Entry& e) const { return {paths_.data() + e.path_at, e.path_size}; }
  // The entry of a path among the first `sorted` entries (sorted by path), or null.
  const Entry* Find(std::string_view path, size_t sorted = SIZE_MAX) const;
  // Sorts the entries by path, the last of equal paths kept (as a JSON object's last key wins).
  void SortUnique();
  std::string paths_;
  std::vector<Entry> entries_;
  bool dirty_ = false;
  int64_t read_last_ = 0, reused_last_ = 0;
};

}  // namespace srf
