#include "build/verify.h"

#include <algorithm>
#include <map>
#include <set>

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

}  // namespace

VerifyReport VerifyScan(const fs::path& scan_root) {
  const ScanFolder scan = ScanFolder::Open(scan_root);
  VerifyReport report;
  const nlohmann::json& stages = scan.manifest().value("stages", nlohmann::json::array());
  // Producer of each output: path -> (digest, stage).
  std::map<std::string, std::pair<std::string, std::string>> produced;
  std::map<std::string, std::vector<std::pair<std::string, std::string>>> consumed;
  // Output folders ("<folder>/", format 3) whose files their stage's listing cannot name: each
  // is checked as one listing digest, like an input folder.
  std::vector<std::pair<std::string, std::pair<std::string, std::string>>> unnamed;
  for (const auto& rec : stages) {
    const std::string stage = rec.value("stage", "?");
    const OutputListing listing = scan.ReadListing(rec);
    if (!listing.problem.empty())
      report.problems.push_back(
          {ListingPath(stage).empty() ? layout::kManifest : ListingPath(stage).generic_string(),
           fmt::format("{}; {}", listing.problem, RerunCommand(stage, scan_root.string()))});
    if (rec.contains("outputs"))
      for (const auto& [path, digest] : rec["outputs"].items()) {
        if (path.size() > 1 && path.back() == '/') {
          if (const auto f = listing.files.find(path); f != listing.files.end())
            for (const auto& [file, d] : f->second) produced[file] = {d, stage};
          else
            unnamed.push_back({path, {digest.get<std::string>(), stage}});
          continue;
        }
        produced[path] = {digest.get<std::string>(), stage};
      }
    if (rec.contains("inputs"))
      for (const auto& [path, digest] : rec["inputs"].items())
        consumed[path].push_back({digest.get<std::string>(), stage});
  }
  // Every file whose digest a check below compares, read on the program's threads (OpenSSL's
  // SHA-256 runs at about a GB/s a core: a doll-scale scan is hundreds of gigabytes). One sorted
  // list of paths and one of digests: at 432 views they are 55,000 files.
  std::vector<std::string> wanted;
  for (const auto& [path, rec] : produced)
    if (rec.first != "missing") wanted.push_back(path);
  // An input folder ("<folder>/", format 2) is recorded as one listing digest. The listing it
  // should have is that of the files below it now and those a stage recorded writing there, each
  // with its producer's digest (the producer check names a changed or missing file) or, for a
  // file no stage wrote, the digest it has now (read here).
  std::map<std::string, std::vector<std::string>> folder_files;
  for (const auto& [path, uses] : consumed) {
    if (path.size() < 2 || path.back() != '/') continue;
    std::set<std::string> files;
    for (std::string& f : scan.ListFiles(path.substr(0, path.size() - 1))) {
      const auto prod = produced.find(f);
      if (prod == produced.end() || prod->second.first == "missing") wanted.push_back(f);
      files.insert(std::move(f));
    }
    for (auto it = produced.lower_bound(path); it != produced.end() && it->first.starts_with(path);
         ++it)
      if (it->second.first != "missing") files.insert(it->first);
    folder_files.emplace(path, std::vector<std::string>(files.begin(), files.end()));
  }
  for (const auto& [path, uses] : consumed) {
    if (folder_files.contains(path)) continue;
    const auto prod = produced.find(path);
    for (const auto& [want, stage] : uses)
      if (want != "missing" && !(prod != produced.end() && prod->second.first == want))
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
  std::vector<std::string> digests(needed.size());
  {
    Progress progress("verify", static_cast<int64_t>(needed.size()));
    ParallelFor(static_cast<int64_t>(needed.size()), [&](int64_t i) {
      const fs::path full = scan.Path(needed[i]);
      digests[i] = fs::is_regular_file(full) ? Sha256File(full) : "missing";
      progress.Advance();
    });
  }
  report.files_checked = static_cast<int64_t>(needed.size());
  auto digest = [&](const std::string& path) -> const std::string& {
    const auto it = std::lower_bound(needed.begin(), needed.end(), path);
    CHECK(it != needed.end() && *it == path);
    return digests[size_t(it - needed.begin())];
  };
  for (const auto& [path, rec] : produced) {
    if (rec.first == "missing") continue;
    const std::string& d = digest(path);
    if (d == "missing")
      report.problems.push_back({path, fmt::format("missing (written by {})", rec.second)});
    else if (d != rec.first)
      report.problems.push_back(
          {path, fmt::format("changed since {} ran (its SHA-256 differs from the one recorded); {}",
                             rec.second, RerunCommand(rec.second, scan_root.string()))});
  }
  for (const auto& [folder, files] : folder_files) {
    std::vector<std::string> expected;
    expected.reserve(files.size());
    for (const std::string& f : files) {
      const auto prod = produced.find(f);
      expected.push_back(prod != produced.end() && prod->second.first != "missing"
                             ? prod->second.first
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
    std::vector<std::string> now;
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
    auto prod = produced.find(path);
    for (const auto& [want, stage] : uses) {
      if (want == "missing") continue;
      if (prod != produced.end() && prod->second.first == want) continue;  // checked above
      const std::string& d = digest(path);
      if (d == "missing")
        report.problems.push_back({path, fmt::format("missing (read by {})", stage)});
      else if (d != want)
        report.problems.push_back({path, fmt::format("changed since {} ran; {}", stage,
                                                     RerunCommand(stage, scan_root.string()))});
    }
  }
  CheckStructuresAndLeftovers(scan, &report);
  return report;
}

}  // namespace srf::build
