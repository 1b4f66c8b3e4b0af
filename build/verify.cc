#include "build/verify.h"

#include <algorithm>
#include <map>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "build/mesh_ply.h"
#include "build/shard.h"
#include "core/calibrated_rig.h"
#include "core/check.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "scan/layout.h"
#include "scan/reflectance_file.h"
#include "scan/scan_folder.h"
#include "scan/surfels_ply.h"

namespace srf::build {

namespace {

// The command that reruns a stage on the scan (named as the user gave it).
std::string RerunCommand(const std::string& stage, const std::string& scan) {
  if (stage == "acquire")
    return "a capture is not repeated into a scan: restore the file, or capture into a new folder";
  if (stage == "sim-truth") return "make the truth scan again: srf sim scan --out NEW_FOLDER";
  if (stage == "calibrate") return fmt::format("rerun calibrate: srf calibrate {} --force", scan);
  if (stage == "calibrate-colmap")
    return fmt::format("rerun calibrate-colmap: srf calibrate {} --method colmap --force", scan);
  if (stage.starts_with("build-"))
    return fmt::format("rerun {}: srf build {} --force", stage, scan);
  if (stage == "render")
    return fmt::format("rerun render: srf render {} --anim ANIM --force", scan);
  return "rerun " + stage;
}

std::string Plural(size_t n, const char* one, const char* many) {
  return fmt::format("{} {}", n, n == 1 ? one : many);
}

}  // namespace

std::string VerifyReport::Summary() const {
  std::string s;
  for (const auto& p : problems) s += fmt::format("{}: {}\n", p.path, p.what);
  for (const auto& w : warnings) s += fmt::format("warning: {}: {}\n", w.path, w.what);
  s += ok() ? fmt::format("{} verified, all intact", Plural(files_checked, "file", "files"))
            : fmt::format("{} verified, {}", Plural(files_checked, "file", "files"),
                          Plural(problems.size(), "problem", "problems"));
  s += warnings.empty() ? "\n"
                        : fmt::format("; {}\n", Plural(warnings.size(), "warning", "warnings"));
  return s;
}

namespace {

// The files with their own structure and checksums, the temporaries left by killed runs and an
// unfinished sharded compression.
void CheckStructuresAndLeftovers(const ScanFolder& scan, VerifyReport* report) {
  // Files with their own structure and checksums.
  auto check = [&](const std::string& rel, const std::function<void(const fs::path&)>& fn) {
    if (!fs::exists(scan.Path(rel))) return;
    try {
      fn(scan.Path(rel));
    } catch (const Error& e) {
      report->problems.push_back({rel, fmt::format("damaged: {}", e.what())});
    }
  };
  check(layout::kReflectance, [](const fs::path& p) { ReflectanceFile(p).VerifyAll(); });
  check(layout::kSurfels, [](const fs::path& p) { (void)ReadSurfelsPly(p); });
  check(layout::kHullMesh, [](const fs::path& p) { (void)ReadMeshPly(p); });
  for (const LeftTemporary& t : scan.FindTemporaries())
    report->warnings.push_back(
        {t.path,
         t.running ? fmt::format("a temporary file of process {}, which is running (a "
                                 "write in progress?)",
                                 t.pid)
         : t.stage.empty()
             ? fmt::format("a temporary file left by a killed srf (pid {}); delete it", t.pid)
             : fmt::format("a temporary file left by a killed run of {} (pid {}); its "
                           "next run removes it",
                           t.stage, t.pid)});
  // A sharded compression in progress: which shards have not finished (build/shard.h).
  if (fs::is_directory(scan.Path(layout::kParts)) &&
      fs::is_regular_file(scan.Path(layout::kCalibratedRig))) {
    const int views = LoadCalibratedRig(scan.Path(layout::kCalibratedRig)).NumViews();
    const auto progress = ReadShardProgress(scan.root(), views);
    if (progress && !progress->problem.empty())
      report->problems.push_back({layout::kParts, progress->problem});
    else if (progress)
      for (const auto& [i, missing] : progress->missing) {
        const Shard shard{i, progress->shards};
        report->problems.push_back(
            {layout::ShardMarkerFile(shard),
             missing.empty()
                 ? fmt::format("shard {} missing: its views have parts but it has not finished "
                               "(rerun: srf build SCAN --shard {})",
                               shard.Name(), shard.Name())
                 : fmt::format("shard {} missing: no intact part for views {} (rerun: srf build "
                               "SCAN --shard {})",
                               shard.Name(), fmt::join(missing, ","), shard.Name())});
      }
  }
}

// A digest as a stage recorded it: a SHA-256, "missing", or anything else (a hand-edited
// scan.json), which matches no file.
struct Recorded {
  enum Kind : uint8_t { kSha256, kMissing, kOther };
  Sha256Digest sha256;
  Kind kind = kOther;
  static Recorded FromText(const std::string& text) {
    Recorded r;
    if (text == "missing")
      r.kind = kMissing;
    else if (Sha256Digest::FromHex(text, &r.sha256))
      r.kind = kSha256;
    return r;
  }
  bool Matches(const FileDigest& now) const { return kind == kSha256 && now && *now == sha256; }
  bool operator==(const Recorded& o) const {
    return kind == o.kind && (kind != kSha256 || sha256 == o.sha256);
  }
  // As a listing line has it; a digest that is not a SHA-256 as "missing" (it matches no file).
  FileDigest AsFile() const { return kind == kSha256 ? FileDigest(sha256) : std::nullopt; }
};

// The producer of each file a stage recorded writing, sorted by path: at 432 views 55,000
// files, about 100 bytes each. A file recorded by several stages is the last one's (a stage
// rerun later wrote it again).
struct Produced {
  std::string path;
  Recorded digest;
  uint16_t stage = 0;  // into Producers::stages
};
class Producers {
 public:
  void Add(std::string path, Recorded digest, const std::string& stage) {
    if (stages_.empty() || stages_.back() != stage) stages_.push_back(stage);
    files_.push_back({std::move(path), digest, uint16_t(stages_.size() - 1)});
  }
  void Sort() {  // after the last Add: the last record of a path wins
    std::stable_sort(files_.begin(), files_.end(),
                     [](const Produced& a, const Produced& b) { return a.path < b.path; });
    size_t kept = 0;
    for (size_t i = 0; i < files_.size(); ++i)
      if (i + 1 == files_.size() || files_[i].path != files_[i + 1].path) {
        if (kept != i) files_[kept] = std::move(files_[i]);  // not onto itself: that empties it
        ++kept;
      }
    files_.resize(kept);
    files_.shrink_to_fit();
  }
  const std::vector<Produced>& files() const { return files_; }
  const std::string& StageOf(const Produced& p) const { return stages_[p.stage]; }
  const Produced* Find(const std::string& path) const {
    const auto it = LowerBound(path);
    return it != files_.end() && it->path == path ? &*it : nullptr;
  }
  std::vector<Produced>::const_iterator LowerBound(const std::string& path) const {
    return std::lower_bound(files_.begin(), files_.end(), path,
                            [](const Produced& p, const std::string& s) { return p.path < s; });
  }

 private:
  std::vector<Produced> files_;
  std::vector<std::string> stages_;
};

// What each stage recorded: the files it wrote (with their stage's listing), the inputs it read.
struct StageFiles {
  Producers produced;
  // An input path -> (recorded digest, stage) for each stage that read it.
  std::map<std::string, std::vector<std::pair<std::string, std::string>>> consumed;
  // Output folders ("<folder>/", format 3) whose files their stage's listing cannot name: each
  // is checked as one listing digest, like an input folder. (folder, (digest, stage))
  std::vector<std::pair<std::string, std::pair<std::string, std::string>>> unnamed;
};

StageFiles ReadStageFiles(const ScanFolder& scan, const fs::path& scan_root, VerifyReport* report) {
  StageFiles out;
  const nlohmann::json& stages = scan.manifest().value("stages", nlohmann::json::array());
  for (const auto& rec : stages) {
    const std::string stage = rec.value("stage", "?");
    OutputListing listing = scan.ReadListing(rec);
    if (!listing.problem.empty())
      report->problems.push_back(
          {ListingPath(stage).empty() ? layout::kManifest : ListingPath(stage).generic_string(),
           fmt::format("{}; {}", listing.problem, RerunCommand(stage, scan_root.string()))});
    if (rec.contains("outputs"))
      for (const auto& [path, digest] : rec["outputs"].items()) {
        if (path.size() > 1 && path.back() == '/') {
          if (const auto f = listing.files.find(path); f != listing.files.end()) {
            for (auto& [file, d] : f->second)
              out.produced.Add(std::move(file), {d, Recorded::kSha256}, stage);
            f->second = {};  // given back before the next stage's listing is read
          } else {
            out.unnamed.push_back({path, {digest.get<std::string>(), stage}});
          }
          continue;
        }
        out.produced.Add(path, Recorded::FromText(digest.get<std::string>()), stage);
      }
    if (rec.contains("inputs"))
      for (const auto& [path, digest] : rec["inputs"].items())
        out.consumed[path].push_back({digest.get<std::string>(), stage});
  }
  out.produced.Sort();
  return out;
}

}  // namespace

VerifyReport VerifyScan(const fs::path& scan_root) {
  const ScanFolder scan = ScanFolder::Open(scan_root);
  VerifyReport report;
  StageFiles recorded = ReadStageFiles(scan, scan_root, &report);
  const Producers& produced = recorded.produced;
  const auto& consumed = recorded.consumed;
  const auto& unnamed = recorded.unnamed;
  // Every file whose digest a check below compares, read on the program's threads (OpenSSL's
  // SHA-256 runs at about a GB/s a core: a doll-scale scan is hundreds of gigabytes). One sorted
  // list of paths and one of digests: at 432 views they are 55,000 files.
  std::vector<std::string> wanted;
  for (const Produced& p : produced.files())
    if (p.digest.kind != Recorded::kMissing) wanted.push_back(p.path);
  // An input folder ("<folder>/", format 2) is recorded as one listing digest. The listing it
  // should have is that of the files below it now and those a stage recorded writing there, each
  // with its producer's digest (the producer check names a changed or missing file) or, for a
  // file no stage wrote, the digest it has now (read here).
  std::map<std::string, std::vector<std::string>> folder_files;
  for (const auto& [path, uses] : consumed) {
    if (path.size() < 2 || path.back() != '/') continue;
    std::vector<std::string> files = scan.ListFiles(path.substr(0, path.size() - 1));
    for (const std::string& f : files) {
      const Produced* prod = produced.Find(f);
      if (!prod || prod->digest.kind == Recorded::kMissing) wanted.push_back(f);
    }
    for (auto it = produced.LowerBound(path);
         it != produced.files().end() && it->path.starts_with(path); ++it)
      if (it->digest.kind != Recorded::kMissing) files.push_back(it->path);
    std::sort(files.begin(), files.end());
    files.erase(std::unique(files.begin(), files.end()), files.end());
    folder_files.emplace(path, std::move(files));
  }
  for (const auto& [path, uses] : consumed) {
    if (folder_files.contains(path)) continue;
    const Produced* prod = produced.Find(path);
    for (const auto& [want, stage] : uses)
      if (want != "missing" && !(prod && prod->digest == Recorded::FromText(want)))
        wanted.push_back(path);
  }
  std::map<std::string, std::vector<std::string>> unnamed_files;
  for (const auto& [path, rec] : unnamed) {
    std::vector<std::string> files = scan.ListFiles(path.substr(0, path.size() - 1));
    wanted.insert(wanted.end(), files.begin(), files.end());
    unnamed_files.emplace(path, std::move(files));
  }
  std::sort(wanted.begin(), wanted.end());
  wanted.erase(std::unique(wanted.begin(), wanted.end()), wanted.end());
  const std::vector<std::string>& needed = wanted;
  std::vector<FileDigest> digests(needed.size());
  {
    Progress progress("verify", static_cast<int64_t>(needed.size()));
    ParallelFor(static_cast<int64_t>(needed.size()), [&](int64_t i) {
      const fs::path full = scan.Path(needed[i]);
      if (fs::is_regular_file(full)) digests[i] = Sha256FileDigest(full);
      progress.Advance();
    });
  }
  report.files_checked = static_cast<int64_t>(needed.size());
  auto digest = [&](const std::string& path) -> const FileDigest& {
    const auto it = std::lower_bound(needed.begin(), needed.end(), path);
    CHECK(it != needed.end() && *it == path);
    return digests[size_t(it - needed.begin())];
  };
  for (const Produced& p : produced.files()) {
    if (p.digest.kind == Recorded::kMissing) continue;
    const FileDigest& d = digest(p.path);
    const std::string& stage = produced.StageOf(p);
    if (!d)
      report.problems.push_back({p.path, fmt::format("missing (written by {})", stage)});
    else if (!p.digest.Matches(d))
      report.problems.push_back(
          {p.path,
           fmt::format("changed since {} ran (its SHA-256 differs from the one recorded); {}",
                       stage, RerunCommand(stage, scan_root.string()))});
  }
  for (const auto& [folder, files] : folder_files) {
    std::vector<FileDigest> expected;
    expected.reserve(files.size());
    for (const std::string& f : files) {
      const Produced* prod = produced.Find(f);
      expected.push_back(prod && prod->digest.kind != Recorded::kMissing ? prod->digest.AsFile()
                                                                         : digest(f));
    }
    const std::string listing = FolderDigest(files, expected);
    for (const auto& [want, stage] : consumed.at(folder)) {
      if (files.empty())
        report.problems.push_back({folder, fmt::format("missing (read by {})", stage)});
      else if (listing != want)
        report.problems.push_back(
            {folder, fmt::format("changed since {} ran (a file below it was added, removed or "
                                 "changed); {}",
                                 stage, RerunCommand(stage, scan_root.string()))});
    }
  }
  for (const auto& [folder, rec] : unnamed) {
    const std::vector<std::string>& files = unnamed_files.at(folder);
    std::vector<FileDigest> now;
    now.reserve(files.size());
    for (const std::string& f : files) now.push_back(digest(f));
    if (files.empty())
      report.problems.push_back({folder, fmt::format("missing (written by {})", rec.second)});
    else if (FolderDigest(files, now) != rec.first)
      report.problems.push_back(
          {folder, fmt::format("changed since {} ran (a file below it was added, removed or "
                               "changed); {}",
                               rec.second, RerunCommand(rec.second, scan_root.string()))});
  }
  for (const auto& [path, uses] : consumed) {
    if (folder_files.contains(path)) continue;
    const Produced* prod = produced.Find(path);
    for (const auto& [want, stage] : uses) {
      if (want == "missing") continue;
      if (prod && prod->digest == Recorded::FromText(want)) continue;  // checked above
      const FileDigest& d = digest(path);
      if (!d)
        report.problems.push_back({path, fmt::format("missing (read by {})", stage)});
      else if (d->Hex() != want)
        report.problems.push_back({path, fmt::format("changed since {} ran; {}", stage,
                                                     RerunCommand(stage, scan_root.string()))});
    }
  }
  CheckStructuresAndLeftovers(scan, &report);
  return report;
}

}  // namespace srf::build
