#include "scan/digest_cache.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "scan/layout.h"
#include "scan/scan_folder.h"

namespace srf {
namespace {

class DigestCacheTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / fmt::format("srf_digest_cache_test_{}", ::getpid());
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "hdr");
    for (int i = 0; i < 5; ++i) {
      files_.push_back(fmt::format("hdr/f{}.exr", i));
      WriteFileAtomic(dir_ / files_.back(), std::string(1000 + i, static_cast<char>('a' + i)));
    }
    // A digest is remembered only when the file's ctime is older than the read's start (the
    // kernel stamps files with a clock of a few ms per tick): let a few ticks pass.
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Overwrites one byte in place and puts the modification time back as it was, as a tool that
  // preserves times would: only the ctime tells.
  void FlipByteKeepingMtime(const std::string& rel) {
    const fs::path p = dir_ / rel;
    struct stat before {};
    ASSERT_EQ(::stat(p.c_str(), &before), 0);
    const int fd = ::open(p.c_str(), O_WRONLY);
    ASSERT_GE(fd, 0);
    ASSERT_EQ(::pwrite(fd, "Z", 1, 10), 1);
    ::close(fd);
    const timespec times[2] = {before.st_atim, before.st_mtim};
    ASSERT_EQ(::utimensat(AT_FDCWD, p.c_str(), times, 0), 0);
    struct stat after {};
    ASSERT_EQ(::stat(p.c_str(), &after), 0);
    ASSERT_EQ(after.st_mtim.tv_nsec, before.st_mtim.tv_nsec);
    ASSERT_EQ(after.st_size, before.st_size);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }

  fs::path dir_;
  std::vector<std::string> files_;
};

TEST_F(DigestCacheTest, ReadsOnceThenReusesAcrossSaveAndLoad) {
  DigestCache cache = DigestCache::Load(dir_);
  const auto first = cache.Digest(dir_, files_);
  EXPECT_EQ(cache.read_last(), 5);
  EXPECT_EQ(cache.reused_last(), 0);
  for (size_t i = 0; i < files_.size(); ++i)
    EXPECT_EQ(DigestText(first[i]), Sha256File(dir_ / files_[i]));
  EXPECT_EQ(cache.Digest(dir_, files_), first);
  EXPECT_EQ(cache.read_last(), 0);
  EXPECT_EQ(cache.reused_last(), 5);

  cache.Save(dir_);
  ASSERT_TRUE(fs::exists(dir_ / layout::kDigestCache));
  DigestCache loaded = DigestCache::Load(dir_);
  EXPECT_EQ(loaded.Digest(dir_, files_), first);
  EXPECT_EQ(loaded.read_last(), 0);
}

TEST_F(DigestCacheTest, AFlippedByteIsReadAgainEvenWithTheMtimePutBack) {
  DigestCache cache = DigestCache::Load(dir_);
  const auto first = cache.Digest(dir_, files_);
  FlipByteKeepingMtime(files_[2]);
  const auto second = cache.Digest(dir_, files_);
  EXPECT_EQ(cache.read_last(), 1);
  EXPECT_NE(second[2], first[2]);
  EXPECT_EQ(DigestText(second[2]), Sha256File(dir_ / files_[2]));
  EXPECT_EQ(second[0], first[0]);
}

TEST_F(DigestCacheTest, AReplacedOrRemovedFileIsNotTakenFromTheCache) {
  DigestCache cache = DigestCache::Load(dir_);
  const auto first = cache.Digest(dir_, files_);
  // Same size, new content through a rename (a new inode).
  WriteFileAtomic(dir_ / files_[1], std::string(1001, 'q'));
  fs::remove(dir_ / files_[3]);
  const auto second = cache.Digest(dir_, files_);
  EXPECT_EQ(DigestText(second[1]), Sha256File(dir_ / files_[1]));
  EXPECT_NE(second[1], first[1]);
  EXPECT_EQ(DigestText(second[3]), "missing");
}

// A cache of one file with the given stat fields (after the digest) and format version.
std::string Entry(const std::string& path, const std::string& fields,
                  const std::string& version = "1") {
  return fmt::format(
      "{{\"format\": \"srfkit-digests\", \"format_version\": {}, \"files\": "
      "{{\"{}\": [\"{}\", {}]}}}}",
      version, path, std::string(64, 'a'), fields);
}

TEST_F(DigestCacheTest, ASavedCacheForgetsFilesThatAreGone) {
  DigestCache cache = DigestCache::Load(dir_);
  cache.Digest(dir_, files_);
  cache.Save(dir_);
  ASSERT_NE(ReadFile(dir_ / layout::kDigestCache).find(files_[4]), std::string::npos);
  fs::remove(dir_ / files_[4]);
  cache.Save(dir_);  // nothing changed: not written
  EXPECT_NE(ReadFile(dir_ / layout::kDigestCache).find(files_[4]), std::string::npos);
  FlipByteKeepingMtime(files_[0]);
  cache.Digest(dir_, {files_[0]});  // a changed entry: the cache is written again
  cache.Save(dir_);
  const std::string text = ReadFile(dir_ / layout::kDigestCache);
  EXPECT_EQ(text.find(files_[4]), std::string::npos);
  EXPECT_NE(text.find(files_[1]), std::string::npos);
  EXPECT_EQ(DigestText(DigestCache::Load(dir_).Digest(dir_, {files_[1]})[0]),
            Sha256File(dir_ / files_[1]));
}

TEST_F(DigestCacheTest, AMalformedCacheIsIgnored) {
  // The well-formed case of the helper is read, in any key order: with the file's own stat, its
  // digest ("aaa...") is taken as remembered.
  FileStat st;
  ASSERT_TRUE(StatFile(dir_ / files_[0], &st));
  const std::string fields =
      fmt::format("{}, {}, {}, {}, {}", st.size, st.inode, st.device, st.mtime_ns, st.ctime_ns);
  WriteFileAtomic(dir_ / layout::kDigestCache, Entry(files_[0], fields));
  EXPECT_EQ(DigestText(DigestCache::Load(dir_).Digest(dir_, files_)[0]), std::string(64, 'a'));
  WriteFileAtomic(dir_ / layout::kDigestCache,
                  fmt::format("{{\"files\": {{\"{}\": [\"{}\", {}]}}, \"format_version\": 1, "
                              "\"format\": \"srfkit-digests\"}}",
                              files_[0], std::string(64, 'b'), fields));
  EXPECT_EQ(DigestText(DigestCache::Load(dir_).Digest(dir_, files_)[0]), std::string(64, 'b'));
  // Paths out of order and one twice (the cache is held sorted): each is found, and of two
  // entries for a path the last is kept, as JSON's last key wins.
  FileStat st1;
  ASSERT_TRUE(StatFile(dir_ / files_[1], &st1));
  const std::string fields1 = fmt::format("{}, {}, {}, {}, {}", st1.size, st1.inode, st1.device,
                                          st1.mtime_ns, st1.ctime_ns);
  WriteFileAtomic(
      dir_ / layout::kDigestCache,
      fmt::format("{{\"format\": \"srfkit-digests\", \"format_version\": 1, \"files\": "
                  "{{\"{}\": [\"{}\", {}], \"{}\": [\"{}\", {}], \"{}\": [\"{}\", {}]}}}}",
                  files_[1], std::string(64, 'd'), fields1, files_[0], std::string(64, 'b'), fields,
                  files_[0], std::string(64, 'c'), fields));
  {
    DigestCache cache = DigestCache::Load(dir_);
    const auto d = cache.Digest(dir_, files_);
    EXPECT_EQ(DigestText(d[0]), std::string(64, 'c'));
    EXPECT_EQ(DigestText(d[1]), std::string(64, 'd'));
    EXPECT_EQ(cache.reused_last(), 2);
    EXPECT_EQ(cache.read_last(), 3);
    // Added entries join the sorted ones: a second call reads nothing.
    const auto again = cache.Digest(dir_, files_);
    EXPECT_EQ(again, d);
    EXPECT_EQ(cache.read_last(), 0);
  }

  for (const std::string& bad : std::vector<std::string>{
           "not json", "{\"format\": \"srfkit-digests\", \"format_version\": 1}",
           "{\"format\": \"srfkit-digests\", \"format_version\": 1, \"files\": "
           "{\"hdr/f0.exr\": [\"abc\", 1, 2, 3, 4, 5]}}",
           "{\"format\": \"srfkit-digests\", \"format_version\": 1, \"files\": "
           "{\"hdr/f0.exr\": [\"" +
               std::string(64, 'a') + "\", \"x\", 2, 3, 4, 5]}}"}) {
    WriteFileAtomic(dir_ / layout::kDigestCache, bad);
    DigestCache cache = DigestCache::Load(dir_);
    const auto d = cache.Digest(dir_, files_);
    EXPECT_EQ(cache.read_last(), 5) << bad;
    EXPECT_EQ(DigestText(d[0]), Sha256File(dir_ / files_[0])) << bad;
  }
  // Read as SAX events: each wrong shape must stop the parse.
  const std::vector<std::string> shapes = {
      Entry("hdr/f0.exr", "1, 2, 3, 4, 5", "2"),
      Entry("hdr/f0.exr", "-1, 2, 3, 4, 5"),
      Entry("hdr/f0.exr", "1, 2, 3, 4"),
      Entry("hdr/f0.exr", "1, 2, 3, 4, 5, 6"),
      Entry("hdr/f0.exr", "1, 2, 3, [4], 5"),
      Entry("hdr/f0.exr", "1, 2, 3, 4, 1.5"),
      Entry("hdr/f0.exr", "1, 2, 3, 4, 99999999999999999999"),
      Entry("hdr/f0.exr", "1, 2, 3, 4, null"),
      R"({"format": "srfkit-digests", "format_version": 1, "files": []})",
      R"({"format": "other", "format_version": 1, "files": {}})",
      R"({"format": "srfkit-digests", "format_version": 1, "files": {}, "files": {}})",
      R"({"format": "srfkit-digests", "format_version": 1, "files": {"a": {}}})",
      "[]",
      "",
      R"({"format": "srfkit-digests", "format_version": 1, "files": {)"};
  for (const std::string& bad : shapes) {
    WriteFileAtomic(dir_ / layout::kDigestCache, bad);
    DigestCache cache = DigestCache::Load(dir_);
    const auto d = cache.Digest(dir_, files_);
    EXPECT_EQ(cache.read_last(), 5) << bad;
    EXPECT_EQ(DigestText(d[0]), Sha256File(dir_ / files_[0])) << bad;
  }
}

// Through the scan folder: a stage whose input changed in place (mtime put back) is stale, and an
// up-to-date check leaves the cache behind, outside every record and listing.
TEST_F(DigestCacheTest, AStageSeesAnInputChangedInPlace) {
  fs::remove_all(dir_);
  ScanFolder scan = ScanFolder::Create(dir_);
  for (const auto& f : files_) WriteFileAtomic(scan.Path(f), std::string(2000, 'x'));
  WriteFileAtomic(scan.Path("srf/out.bin"), "out");
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  StageRecord r = scan.BeginStage("build", {}, {"hdr"});
  scan.FinishStage(r, {"srf"});
  ScanFolder again = ScanFolder::Open(dir_);
  EXPECT_TRUE(again.IsUpToDate(again.BeginStage("build", {}, {"hdr"})));
  ASSERT_TRUE(fs::exists(dir_ / layout::kDigestCache));
  DigestCache remembered = DigestCache::Load(dir_);
  remembered.Digest(dir_, files_);
  EXPECT_EQ(remembered.read_last(), 0);
  // The files, out.bin, scan.json and the stage's listing.
  EXPECT_EQ(scan.ListFiles(".").size(), files_.size() + 3);

  FlipByteKeepingMtime(files_[4]);
  ScanFolder changed = ScanFolder::Open(dir_);
  EXPECT_FALSE(changed.IsUpToDate(changed.BeginStage("build", {}, {"hdr"})));
}

// The digest cache is written entry by entry: its bytes are those of the DOM it used to build.
TEST_F(DigestCacheTest, DigestCacheFileIsTheDumpOfItsEntries) {
  std::vector<std::string> files;
  for (int i = 0; i < 40; ++i) {
    files.push_back(fmt::format("hdr/f{:02d} \"odd\" caf\u00e9.exr", i));
    WriteFileAtomic(dir_ / files.back(), std::string(100 + i, 'x'));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // as in SetUp
  DigestCache cache = DigestCache::Load(dir_);
  const std::vector<FileDigest> digests = cache.Digest(dir_, files);
  cache.Save(dir_);
  const std::string text = ReadFile(dir_ / layout::kDigestCache);
  const nlohmann::json parsed = nlohmann::json::parse(text);
  EXPECT_EQ(text, parsed.dump() + "\n");
  ASSERT_EQ(parsed["files"].size(), files.size());
  for (size_t i = 0; i < files.size(); ++i) {
    const nlohmann::json& e = parsed["files"][files[i]];
    ASSERT_EQ(e.size(), 6u);
    EXPECT_EQ(e[0], DigestText(digests[i]));
    EXPECT_EQ(e[1], 100 + i);
  }
  // And it loads back: every file is taken from the cache.
  DigestCache again = DigestCache::Load(dir_);
  EXPECT_EQ(again.Digest(dir_, files), digests);
  EXPECT_EQ(again.read_last(), 0);
}

}  // namespace
}  // namespace srf
