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
// outputs are paths relative to the scan folder. A folder, input or output, is one digest of its
// listing (FolderDigest), so a capture of 25,920 images records one entry, not 25,920; the
// listing itself, each file with its SHA-256, is the stage's file under listings/ (ListingPath),
// which `srf verify` reads to name a changed file. So every stage holds a manifest of a few KB.
// BeginStage, IsUpToDate and FinishStage take a file's digest from the scan's digest cache while
// its stat is unchanged (scan/digest_cache.h), so an up-to-date stage reads no image again;
// `srf verify` reads every file.

#include <map>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/fs.h"
#include "scan/digest_cache.h"

namespace srf {

// 2: an input folder is recorded as "<folder>/" -> FolderDigest (1: every file below it).
// 3: an output folder too, with its files in the stage's listing (ListingPath); 2 listed every
// output file in scan.json (55,000 entries, 5.9 MB at 432 views, held by every stage).
inline constexpr int kScanFormatVersion = 3;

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
  // An output file -> its SHA-256; an output folder, as "<folder>/" -> FolderDigest of the files
  // below it (each listed in ListingPath(stage)); an output with no file -> "missing".
  std::map<std::string, std::string> outputs;
  // Every input file -> its SHA-256, as BeginStage read them, when it was asked to keep them;
  // not stored (a stage's shards key their parts by the files of their views).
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
// The same over digests as bytes, nullopt written "missing".
std::string FolderDigest(std::span<const std::string> files, std::span<const FileDigest> digests);
// One line of a listing: "<sha256>  <path>\n".
std::string ListingLine(std::string_view digest, std::string_view file);
// The digest of a listing, its lines added one at a time (what FolderDigest folds).
class ListingDigest {
 public:
  void Add(std::string_view digest, std::string_view file);  // the line ListingLine gives
  std::string FinalHex() { return sha_.FinalHex(); }

 private:
  Sha256 sha_;
  std::string line_;  // reused for each line
};
// Where a stage's output folders have their files listed, one ListingLine each (what `sha256sum`
// prints, so `cd SCAN && sha256sum -c listings/acquire.sha256` checks a capture), relative to the
// scan; empty for a stage name that is not lower-case letters, digits, '-' and '_'.
fs::path ListingPath(const std::string& stage);

// How many files a stage record wrote: its "output_files" (format 3), else its outputs' count.
int64_t OutputFiles(const nlohmann::json& record);

// What a stage's listing says of its recorded output folders (ScanFolder::ReadListing).
struct OutputListing {
  // Each output folder ("<folder>/") whose lines in the listing hash to its recorded digest ->
  // its files with their digests, in the listing's order.
  std::map<std::string, std::vector<std::pair<std::string, Sha256Digest>>> files;
  // The output folders it cannot name the files of, and why (the listing is missing, malformed,
  // or not of the recorded run), a phrase to follow the listing's path; empty when every folder's
  // files are named.
  std::vector<std::string> unnamed;
  std::string problem;
};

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
  // `keep_input_files`: fill the record's input_files (25,920 entries for a paper-count
  // capture, so only for the stage that uses them).
  StageRecord BeginStage(const std::string& stage, const nlohmann::json& options,
                         const std::vector<std::string>& inputs,
                         bool keep_input_files = false) const;
  // True when the last run of this stage succeeded with the same options, input digests and tool
  // version (unless `same_tool` is false: a capture stays valid whichever srf made it), and
  // every output it recorded still has its recorded digest (one recorded "missing" is still
  // absent).
  bool IsUpToDate(const StageRecord& begun, bool same_tool = true) const;
  // Digests the outputs and writes scan.json atomically with the record in place of the old one.
  void FinishStage(StageRecord record, const std::vector<std::string>& outputs,
                   const std::string& status = "ok");
  // For a stage just found up to date whose record an older srf wrote (format 2 listed every
  // output file in scan.json): records its outputs again as FinishStage would now, an output
  // folder as one digest with its files in the listing, keeping the rest of the record (its
  // time, options, inputs). Only when the folders' files and digests are exactly those the old
  // record listed; returns whether the record was rewritten. A capture is never repeated to
  // make its record smaller, so `srf acquire` and `srf run` call this where they skip it.
  bool UpgradeOutputs(const std::string& stage, const std::vector<std::string>& outputs);
  // The last record of a stage, or null.
  const nlohmann::json* LastRecord(const std::string& stage) const;
  // The stage records in kStageOrder, others after them in record order.
  std::vector<const nlohmann::json*> StagesInPipelineOrder() const;
  // Reads the listing of a stage record's output folders (ListingPath). Its lines are outside
  // input: each must be "<sha256>  <path>" with a path inside the scan; a record without output
  // folders reads nothing.
  OutputListing ReadListing(const nlohmann::json& record) const;
  // Every temporary file of AtomicOutput in the scan, sorted by path.
  std::vector<LeftTemporary> FindTemporaries() const;

  // Every regular file under relative (a file or a folder), relative to the root, sorted;
  // skips temporaries (*.tmp.*), the lock and the digest cache.
  std::vector<std::string> ListFiles(const std::string& relative) const;

 private:
  explicit ScanFolder(fs::path root) : root_(std::move(root)) {}
  // The digests of paths as a record keeps them: a file -> its SHA-256, a folder -> "<folder>/"
  // -> FolderDigest, a path with no file -> "missing". When given, files gets every file's
  // digest and listing the ListingLines of the folders' files.
  void DigestPaths(const std::vector<std::string>& paths,
                   std::map<std::string, std::string>* entries,
                   std::map<std::string, std::string>* files, std::string* listing) const;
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
