#pragma once
// The scan folder (ARCHITECTURE.md section 4): one folder per object that every stage reads and
// writes.
//
//   ScanFolder scan = ScanFolder::Create("doll/", rig_yaml_text);  // or ScanFolder::Open
//   ScanLock lock(scan);                          // one writer at a time
//   StageRecord rec = scan.BeginStage("build", options_json, {"calib/rig.json", "hdr"});
//   if (scan.IsUpToDate(rec)) return;             // same options, same inputs, outputs intact
//   ... write outputs with AtomicOutput ...
//   scan.FinishStage(rec, {"hull/surfels.ply"});  // digests outputs, records the run
//
// scan.json holds the format version, the tool version and one record per stage (its effective
// options, the digests of its inputs and outputs, status, start time and duration). Inputs and
// outputs are paths relative to the scan folder. An output folder stands for every file below it,
// each with its SHA-256; an input folder is one digest of its listing (FolderDigest), so a stage
// that reads 25,920 images records one entry, not 25,920 (the producer's outputs name each file).
// BeginStage, IsUpToDate and FinishStage take a file's digest from the scan's digest cache while
// its stat is unchanged (scan/digest_cache.h), so an up-to-date stage reads no image again;
// `srf verify` reads every file.

#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/fs.h"
#include "scan/digest_cache.h"

namespace srf {

// 2: an input folder is recorded as "<folder>/" -> FolderDigest (1: every file below it).
inline constexpr int kScanFormatVersion = 2;

// The stages in pipeline order, as listings show them (`srf scan info`, the report): a stage
// rerun later keeps its place. Stages not named here follow in record order.
inline constexpr const char* kStageOrder[] = {"sim-truth",        "acquire",           "calibrate",
                                              "calibrate-colmap", "build-silhouettes", "build-hull",
                                              "build-surfels",    "build-reflectance", "render"};

// A temporary file of AtomicOutput (`<name>.tmp.<pid>.<n>`, core/fs.h) found in a scan.
struct LeftTemporary {
  std::string path;      // relative to the scan
  int pid = 0;           // the process that was writing it
  bool running = false;  // a process with that id runs: a write in progress (or a reused id)
  std::string stage;     // the stage that writes `<name>` or its folder's files, or ""
};

struct StageRecord {
  std::string stage;
  nlohmann::json options;
  // An input file -> its SHA-256; an input folder, as "<folder>/" -> FolderDigest of the files
  // below it; an input with no file -> "missing".
  std::map<std::string, std::string> inputs;
  std::map<std::string, std::string> outputs;  // every output file -> its SHA-256 (or "missing")
  // Every input file -> its SHA-256, as BeginStage read them; not stored (a stage's shards key
  // their parts by the files of their views).
  std::map<std::string, std::string> input_files;
  std::string status;  // "ok" or "failed"
  std::string started_utc;
  double seconds = 0;
  double start_steady = 0;  // not stored
};

// The digest of a folder's listing: SHA-256 of one line "<sha256>  <path>\n" per file, in the
// order given (ListFiles': sorted by path), the lines `sha256sum` prints. So, in the scan folder,
//   find hdr -type f ! -name '*.tmp.*' | LC_ALL=C sort | xargs sha256sum | sha256sum
// prints the digest recorded for input "hdr/".
std::string FolderDigest(const std::vector<std::string>& files,
                         const std::vector<std::string>& digests);

class ScanFolder {
 public:
  // Creates the folder (it must be absent or empty) with a fresh scan.json.
  static ScanFolder Create(const fs::path& root);
  // Opens an existing scan; InputError when scan.json is missing, malformed or of a newer format,
  // or when a stage record names an input or output outside the scan folder (an absolute path, a
  // ".." that climbs out, a symbolic link that leads out): every path read from scan.json stays
  // inside the scan.
  static ScanFolder Open(const fs::path& root);

  const fs::path& root() const { return root_; }
  fs::path Path(const std::string& relative) const { return root_ / relative; }
  const nlohmann::json& manifest() const { return manifest_; }

  // Digests the given inputs now and stamps the start time. First removes what a killed run of
  // this stage left, as SQLite rolls back a hot journal: the temporaries beside the outputs it
  // last recorded whose writer is no longer running (shards on other machines write only to
  // their own files, never to a stage's recorded outputs).
  StageRecord BeginStage(const std::string& stage, const nlohmann::json& options,
                         const std::vector<std::string>& inputs) const;
  // True when the last run of this stage succeeded with the same options, input digests and tool
  // version (unless `same_tool` is false: a capture stays valid whichever srf made it), and
  // every output it recorded still has its recorded digest (one recorded "missing" is still
  // absent).
  bool IsUpToDate(const StageRecord& begun, bool same_tool = true) const;
  // Digests the outputs and writes scan.json atomically with the record in place of the old one.
  void FinishStage(StageRecord record, const std::vector<std::string>& outputs,
                   const std::string& status = "ok");
  // The last record of a stage, or null.
  const nlohmann::json* LastRecord(const std::string& stage) const;
  // The stage records in kStageOrder, others after them in record order.
  std::vector<const nlohmann::json*> StagesInPipelineOrder() const;
  // Every temporary file of AtomicOutput in the scan, sorted by path.
  std::vector<LeftTemporary> FindTemporaries() const;

  // Every regular file under relative (a file or a folder), relative to the root, sorted;
  // skips temporaries (*.tmp.*), the lock and the digest cache.
  std::vector<std::string> ListFiles(const std::string& relative) const;

 private:
  explicit ScanFolder(fs::path root) : root_(std::move(root)) {}
  std::map<std::string, std::string> Digest(const std::vector<std::string>& paths) const;
  // The record's inputs (files, folders' listings, "missing") and every input file's digest.
  void DigestInputs(const std::vector<std::string>& paths, StageRecord* record) const;
  DigestCache& Digests() const;
  void Save() const;
  fs::path root_;
  nlohmann::json manifest_;
  // Loaded at the first digest; shared by copies of this object, saved with scan.json and after
  // IsUpToDate.
  mutable std::shared_ptr<DigestCache> digests_;
};

// An exclusive lock on a scan (flock on SCAN/.lock), held for the object's lifetime. A second
// process gets RuntimeError naming the holder's pid, immediately rather than waiting.
class ScanLock {
 public:
  explicit ScanLock(const fs::path& root);
  ~ScanLock();
  ScanLock(const ScanLock&) = delete;
  ScanLock& operator=(const ScanLock&) = delete;

 private:
  int fd_ = -1;
};

// Current time as ISO 8601 UTC, e.g. 2026-12-12T23:59:01Z.
std::string NowUtc();

}  // namespace srf
