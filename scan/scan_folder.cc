#include "scan/scan_folder.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <ctime>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "core/error.h"
#include "core/version.h"
#include "scan/json_file.h"
#include "scan/layout.h"

namespace srf {
namespace {

double SteadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// The writer's pid of an AtomicOutput temporary `<name>.tmp.<pid>.<n>`, or 0 for another name.
int TemporaryWriter(const std::string& name, std::string* real_name) {
  const size_t at = name.rfind(".tmp.");
  if (at == std::string::npos || at == 0) return 0;
  const std::string tail = name.substr(at + 5);
  const size_t dot = tail.find('.');
  if (dot == 0 || dot == std::string::npos || dot + 1 == tail.size()) return 0;
  const auto digits = [](const std::string& t) {
    return !t.empty() && t.size() < 10 &&
           std::all_of(t.begin(), t.end(), [](char c) { return c >= '0' && c <= '9'; });
  };
  if (!digits(tail.substr(0, dot)) || !digits(tail.substr(dot + 1))) return 0;
  *real_name = name.substr(0, at);
  return std::stoi(tail.substr(0, dot));
}

// kill(pid, 0) fails with ESRCH only when no process has that id (EPERM: one runs as another
// user).
bool ProcessRuns(int pid) { return ::kill(pid, 0) == 0 || errno != ESRCH; }

bool IsTemporary(const fs::path& p) {
  const std::string name = p.filename().string();
  return name.find(".tmp.") != std::string::npos || name == layout::kLock ||
         name == layout::kDigestCache;
}

// The folders of a scan with their symbolic links resolved, each resolved once: a scan's
// thousands of recorded files sit in a few dozen folders.
using ResolvedFolders = std::map<fs::path, fs::path>;

// Why a path recorded in scan.json does not name a place inside the scan folder, or "" when it
// does: it must be relative, must not climb out with "..", and must not lead out through a
// symbolic link (the stages and `srf verify` open these paths, and open follows links).
std::string OutsideTheScan(const fs::path& canonical_root, const std::string& entry,
                           ResolvedFolders* folders) {
  if (entry.empty()) return "an empty path";
  const fs::path p(entry);
  if (p.has_root_path()) return "an absolute path";
  const fs::path normal = p.lexically_normal();
  if (!normal.empty() && *normal.begin() == "..") return "a path that leaves it through \"..\"";
  std::error_code ec;
  // weakly_canonical(root / normal), with the folder's resolution shared by its files: the file
  // itself is resolved only where it is a link.
  const fs::path parent = normal.parent_path();
  auto it = folders->find(parent);
  if (it == folders->end()) {
    const fs::path folder = fs::weakly_canonical(canonical_root / parent, ec);
    if (ec) return "";  // nothing on disk to follow (a missing file is a verify finding)
    it = folders->emplace(parent, folder).first;
  }
  fs::path resolved = it->second / normal.filename();
  if (fs::is_symlink(fs::symlink_status(resolved, ec))) {
    resolved = fs::weakly_canonical(resolved, ec);
    if (ec) return "";
  }
  const fs::path rel = resolved.lexically_normal().lexically_relative(canonical_root);
  if (rel.empty() || *rel.begin() == "..")
    return fmt::format("a path whose symbolic link leads to {}", resolved.string());
  return "";
}

// A stage record's inputs and outputs: relative path -> SHA-256 (or "missing"), every path
// inside the scan folder.
void CheckRecordFiles(const fs::path& mf, const fs::path& canonical_root,
                      const nlohmann::json& record, ResolvedFolders* folders) {
  const std::string stage = record["stage"].get<std::string>();
  for (const char* key : {"inputs", "outputs"}) {
    if (!record.contains(key)) continue;
    const nlohmann::json& files = record[key];
    const std::string field = fmt::format("stage \"{}\": {}", stage, key);
    if (!files.is_object())
      throw InputError(mf.string(), field, "expected an object of relative path -> SHA-256");
    for (const auto& [entry, digest] : files.items()) {
      if (!digest.is_string())
        throw InputError(mf.string(), fmt::format("{}: \"{}\"", field, entry),
                         "expected a SHA-256 as a string");
      // A folder is "<folder>/": the folder's own path must stay inside.
      const std::string path =
          entry.size() > 1 && entry.back() == '/' ? entry.substr(0, entry.size() - 1) : entry;
      const std::string why = OutsideTheScan(canonical_root, path, folders);
      if (!why.empty())
        throw InputError(mf.string(), fmt::format("{}: \"{}\"", field, entry),
                         fmt::format("malformed manifest: expected a path inside the scan folder, "
                                     "got {}",
                                     why));
    }
  }
}

// True when record[key] holds exactly these path -> digest pairs: the comparison with
// nlohmann::json(digests), without building that copy of every path and digest.
bool SameDigests(const nlohmann::json& record, const char* key,
                 const std::map<std::string, std::string>& digests) {
  const auto found = record.find(key);
  if (found == record.end()) return digests.empty();
  if (!found->is_object() || found->size() != digests.size()) return false;
  auto it = digests.begin();
  for (const auto& [path, digest] : found->items()) {  // both in key order
    if (path != it->first || !digest.is_string() ||
        digest.get_ref<const std::string&>() != it->second)
      return false;
    ++it;
  }
  return true;
}

// The files a record's outputs stand for: its folders' lines in the listing and its files.
int64_t CountOutputFiles(const std::map<std::string, std::string>& outputs,
                         const std::string& listing) {
  int64_t n = std::count(listing.begin(), listing.end(), '\n');
  for (const auto& [key, digest] : outputs) n += key.back() != '/' && digest != "missing";
  return n;
}

}  // namespace

std::string FolderDigest(const std::vector<std::string>& files,
                         const std::vector<std::string>& digests) {
  if (files.size() != digests.size())
    throw RuntimeError("FolderDigest: one digest per file expected");
  ListingDigest listing;
  for (size_t i = 0; i < files.size(); ++i) listing.Add(digests[i], files[i]);
  return listing.FinalHex();
}

std::string FolderDigest(std::span<const std::string> files, std::span<const FileDigest> digests) {
  if (files.size() != digests.size())
    throw RuntimeError("FolderDigest: one digest per file expected");
  ListingDigest listing;
  for (size_t i = 0; i < files.size(); ++i) listing.Add(DigestText(digests[i]), files[i]);
  return listing.FinalHex();
}

int64_t OutputFiles(const nlohmann::json& record) {
  const auto n = record.find("output_files");
  if (n != record.end() && n->is_number_unsigned()) return n->get<int64_t>();
  const auto o = record.find("outputs");
  return o != record.end() && o->is_object() ? int64_t(o->size()) : 0;
}

namespace {
void AppendListingLine(std::string* out, std::string_view digest, std::string_view file) {
  out->append(digest).append("  ").append(file).push_back('\n');
}
}  // namespace

std::string ListingLine(std::string_view digest, std::string_view file) {
  std::string line;
  AppendListingLine(&line, digest, file);
  return line;
}

void ListingDigest::Add(std::string_view digest, std::string_view file) {
  line_.clear();
  AppendListingLine(&line_, digest, file);
  sha_.Update(line_.data(), line_.size());
}

fs::path ListingPath(const std::string& stage) {
  const bool plain = !stage.empty() && std::all_of(stage.begin(), stage.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-' || c == '_';
  });
  if (!plain) return {};
  return layout::Listing(stage);
}

std::string NowUtc() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

ScanFolder ScanFolder::Create(const fs::path& root) {
  std::error_code ec;
  if (fs::exists(root) && !fs::is_empty(root, ec))
    throw InputError(root.string(), "", "expected a new or empty folder for the scan");
  fs::create_directories(root, ec);
  if (ec)
    throw RuntimeError(
        fmt::format("{}: cannot create the scan folder: {}", root.string(), ec.message()));
  ScanFolder s(root);
  s.manifest_ = {{"format", "srfkit-scan"},
                 {"format_version", kScanFormatVersion},
                 {"tool_version", fmt::format("{} ({})", kVersion, kGitRevision)},
                 {"created_utc", NowUtc()},
                 {"stages", nlohmann::json::array()}};
  s.Save();
  return s;
}

ScanFolder ScanFolder::Open(const fs::path& root) {
  const fs::path mf = root / layout::kManifest;
  if (!fs::exists(mf))
    throw InputError(mf.string(), "",
                     "not a scan folder (no scan.json); create one with srf acquire");
  ScanFolder s(root);
  try {
    s.manifest_ = nlohmann::json::parse(ReadFile(mf));
  } catch (const nlohmann::json::exception& e) {  // also out_of_range: a number overflow
    throw InputError(mf.string(), "", fmt::format("malformed JSON: {}", e.what()));
  }
  const auto& m = s.manifest_;
  if (!m.is_object() || !m.contains("format") || m["format"] != "srfkit-scan")
    throw InputError(mf.string(), "format", "expected \"srfkit-scan\"");
  if (!m.contains("format_version") || !m["format_version"].is_number_integer())
    throw InputError(mf.string(), "format_version", "expected an integer");
  if (m["format_version"].get<int>() > kScanFormatVersion)
    throw InputError(mf.string(), "format_version",
                     fmt::format("expected at most {} (written by a newer srfkit?), got {}",
                                 kScanFormatVersion, m["format_version"].get<int>()));
  if (!m.contains("stages") || !m["stages"].is_array())
    throw InputError(mf.string(), "stages", "expected a list of stage records");
  for (const auto& r : m["stages"])
    if (!r.is_object() || !r.contains("stage") || !r["stage"].is_string())
      throw InputError(mf.string(), "stages", "expected stage records with a \"stage\" name");
  std::error_code ec;
  fs::path canonical_root = fs::canonical(root, ec);
  if (ec) canonical_root = fs::absolute(root).lexically_normal();
  ResolvedFolders folders;
  for (const auto& r : m["stages"]) CheckRecordFiles(mf, canonical_root, r, &folders);
  return s;
}

std::vector<std::string> ScanFolder::ListFiles(const std::string& relative) const {
  std::vector<std::string> out;
  const fs::path p = root_ / relative;
  if (fs::is_regular_file(p)) {
    out.push_back(relative);
  } else if (fs::is_directory(p)) {
    for (const auto& e : fs::recursive_directory_iterator(p)) {
      // The iterator's paths extend p lexically: no need to resolve them (fs::relative reads
      // every link of every component).
      if (e.is_regular_file() && !IsTemporary(e.path()))
        out.push_back((fs::path(relative) / e.path().lexically_relative(p))
                          .lexically_normal()
                          .generic_string());
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

DigestCache& ScanFolder::Digests() const {
  if (!digests_) digests_ = std::make_shared<DigestCache>(DigestCache::Load(root_));
  return *digests_;
}

void ScanFolder::DigestPaths(const std::vector<std::string>& paths,
                             std::map<std::string, std::string>* entries,
                             std::map<std::string, std::string>* files_out,
                             std::string* listing) const {
  std::map<std::string, std::string>& d = *entries;
  // Every file of every path, digested in one batch on the program's threads; then each folder's
  // files folded into its listing digest.
  std::vector<std::string> files;
  std::vector<std::pair<std::string, std::pair<size_t, size_t>>> folders;  // key -> [begin, end)
  for (std::string rel : paths) {
    while (rel.size() > 1 && rel.back() == '/') rel.pop_back();
    std::vector<std::string> under = ListFiles(rel);
    if (under.empty()) {
      d[rel] = "missing";
    } else if (fs::is_directory(root_ / rel)) {
      folders.push_back({rel + "/", {files.size(), files.size() + under.size()}});
    } else {
      d[rel] = "";  // filled below
    }
    if (files.empty())
      files = std::move(under);  // one folder's 25,920 files are not copied
    else
      files.insert(files.end(), std::make_move_iterator(under.begin()),
                   std::make_move_iterator(under.end()));
  }
  const std::vector<FileDigest> digests = Digests().Digest(root_, files);
  for (size_t i = 0; i < files.size(); ++i)
    if (auto it = d.find(files[i]); it != d.end() && it->second.empty())
      it->second = DigestText(digests[i]);
  const std::span<const std::string> all_files(files);
  const std::span<const FileDigest> all_digests(digests);
  for (const auto& [key, range] : folders) {
    const size_t b = range.first, n = range.second - range.first;
    d[key] = FolderDigest(all_files.subspan(b, n), all_digests.subspan(b, n));
    if (listing)
      for (size_t i = b; i < b + n; ++i)
        AppendListingLine(listing, DigestText(digests[i]), files[i]);
  }
  if (files_out)
    for (size_t i = 0; i < files.size(); ++i)
      files_out->emplace(std::move(files[i]), DigestText(digests[i]));
}

OutputListing ScanFolder::ReadListing(const nlohmann::json& record) const {
  OutputListing out;
  std::map<std::string, std::string> folders;  // "<folder>/" -> recorded digest
  const nlohmann::json outputs = record.value("outputs", nlohmann::json::object());
  for (const auto& [key, digest] : outputs.items())
    if (key.size() > 1 && key.back() == '/' && digest.is_string())
      folders[key] = digest.get<std::string>();
  if (folders.empty()) return out;
  const std::string stage = record.value("stage", "");
  const fs::path rel = ListingPath(stage);
  std::vector<std::pair<std::string, Sha256Digest>> lines;  // (path, digest)
  if (rel.empty()) {
    out.problem = fmt::format("no listing for stage \"{}\" (not a plain name)", stage);
  } else if (!fs::is_regular_file(root_ / rel)) {
    out.problem = "missing";
  } else {
    std::error_code ec;
    fs::path canonical_root = fs::canonical(root_, ec);
    if (ec) canonical_root = fs::absolute(root_).lexically_normal();
    ResolvedFolders resolved;
    const std::string text = ReadFile(root_ / rel);
    size_t at = 0;
    for (int line = 1; at < text.size() && out.problem.empty(); ++line) {
      const size_t end = text.find('\n', at);
      const std::string_view l(text.data() + at,
                               (end == std::string::npos ? text.size() : end) - at);
      Sha256Digest digest;
      const bool hex = l.size() > 66 && Sha256Digest::FromHex(l.substr(0, 64), &digest);
      const std::string path(hex ? l.substr(66) : std::string_view());
      if (end == std::string::npos || !hex || l.substr(64, 2) != "  " ||
          !OutsideTheScan(canonical_root, path, &resolved).empty())
        out.problem = fmt::format("line {}: expected \"<sha256>  <path inside the scan>\"", line);
      else
        lines.emplace_back(path, digest);
      at = end == std::string::npos ? text.size() : end + 1;
    }
  }
  // Each folder's lines hashed where they lie (no copy of 25,920 lines to compare), then handed
  // to the folders they prove.
  std::vector<std::string> proven;
  for (const auto& [folder, digest] : folders) {
    if (out.problem.empty()) {
      ListingDigest listing;
      for (const auto& [path, d] : lines)
        if (path.starts_with(folder)) listing.Add(d.Hex(), path);
      if (listing.FinalHex() == digest) {
        proven.push_back(folder);
        continue;
      }
    }
    out.unnamed.push_back(folder);
    if (out.problem.empty())
      out.problem = fmt::format("its files below {} are not those scan.json records", folder);
  }
  for (const std::string& folder : proven) out.files[folder];
  for (auto& line : lines) {
    std::vector<std::pair<std::string, Sha256Digest>>* last = nullptr;
    for (const std::string& folder : proven)
      if (line.first.starts_with(folder)) {
        if (last) last->push_back(line);
        last = &out.files[folder];
      }
    if (last) last->push_back(std::move(line));
  }
  return out;
}

std::vector<LeftTemporary> ScanFolder::FindTemporaries() const {
  // Who writes what: a recorded output by its path, else by its folder (the first stage in
  // pipeline order with an output there).
  // A recorded output folder ("<folder>/") writes everything below it.
  std::map<std::string, std::string> by_file, by_folder, by_tree;
  for (const nlohmann::json* rec : StagesInPipelineOrder()) {
    const std::string stage = rec->value("stage", "");
    const nlohmann::json outputs = rec->value("outputs", nlohmann::json::object());
    for (const auto& [path, digest] : outputs.items()) {
      if (path.size() > 1 && path.back() == '/') {
        by_tree.emplace(path.substr(0, path.size() - 1), stage);
        continue;
      }
      by_file.emplace(path, stage);
      by_folder.emplace(fs::path(path).parent_path().generic_string(), stage);
    }
  }
  const auto tree_writer = [&](fs::path folder) -> std::string {
    for (; !folder.empty(); folder = folder.parent_path())
      if (const auto t = by_tree.find(folder.generic_string()); t != by_tree.end())
        return t->second;
    return "";
  };
  std::vector<LeftTemporary> out;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(root_, ec); !ec && it != fs::end(it);
       it.increment(ec)) {
    std::string real_name;
    const int pid = TemporaryWriter(it->path().filename().string(), &real_name);
    if (pid <= 0 || !it->is_regular_file(ec)) continue;
    LeftTemporary t;
    t.path = fs::relative(it->path(), root_).generic_string();
    t.pid = pid;
    t.running = ProcessRuns(pid);
    const fs::path rel = fs::path(t.path).parent_path();
    const std::string real = (rel / real_name).generic_string();
    if (const auto f = by_file.find(real); f != by_file.end())
      t.stage = f->second;
    else if (const auto d = by_folder.find(rel.generic_string()); d != by_folder.end())
      t.stage = d->second;
    else
      t.stage = tree_writer(rel);
    out.push_back(std::move(t));
  }
  std::sort(out.begin(), out.end(),
            [](const LeftTemporary& a, const LeftTemporary& b) { return a.path < b.path; });
  return out;
}

StageRecord ScanFolder::BeginStage(const std::string& stage, const nlohmann::json& options,
                                   const std::vector<std::string>& inputs,
                                   bool keep_input_files) const {
  for (const LeftTemporary& t : FindTemporaries()) {
    if (t.stage != stage || t.running) continue;
    std::error_code ec;
    if (fs::remove(root_ / t.path, ec))
      spdlog::info("removed {}, left by a killed run of {} (pid {})", t.path, stage, t.pid);
  }
  StageRecord r;
  r.stage = stage;
  r.options = options;
  DigestPaths(inputs, &r.inputs, keep_input_files ? &r.input_files : nullptr, nullptr);
  r.started_utc = NowUtc();
  r.start_steady = SteadySeconds();
  return r;
}

const nlohmann::json* ScanFolder::LastRecord(const std::string& stage) const {
  const auto& stages = manifest_["stages"];
  for (auto it = stages.rbegin(); it != stages.rend(); ++it)
    if (it->value("stage", "") == stage) return &*it;
  return nullptr;
}

std::vector<const nlohmann::json*> ScanFolder::StagesInPipelineOrder() const {
  std::vector<const nlohmann::json*> out;
  for (const auto& rec : manifest_["stages"]) out.push_back(&rec);
  const auto rank = [](const nlohmann::json* rec) {
    const std::string stage = rec->value("stage", "");
    const auto* end = std::end(kStageOrder);
    return std::find_if(std::begin(kStageOrder), end, [&](const char* s) { return stage == s; }) -
           std::begin(kStageOrder);
  };
  std::stable_sort(out.begin(), out.end(), [&](const nlohmann::json* a, const nlohmann::json* b) {
    return rank(a) < rank(b);
  });
  return out;
}

bool ScanFolder::IsUpToDate(const StageRecord& begun, bool same_tool) const {
  const nlohmann::json* last = LastRecord(begun.stage);
  if (!last || last->value("status", "") != "ok") return false;
  if ((*last)["options"] != begun.options) return false;
  if (!SameDigests(*last, "inputs", begun.inputs)) return false;
  // Another build of srf may compute a stage differently.
  if (same_tool &&
      last->value("tool_version", "") != fmt::format("{} ({})", kVersion, kGitRevision))
    return false;
  // Every output as recorded: a file by its digest, a folder ("<folder>/", format 3) by its
  // listing's, one recorded "missing" (a capture without targets) as still absent.
  std::vector<std::string> paths;
  for (const auto& [rel, digest] : (*last)["outputs"].items()) paths.push_back(rel);
  std::map<std::string, std::string> now;
  DigestPaths(paths, &now, nullptr, nullptr);
  Digests().Save(root_);
  return SameDigests(*last, "outputs", now);
}

bool ScanFolder::UpgradeOutputs(const std::string& stage, const std::vector<std::string>& outputs) {
  nlohmann::json* last = nullptr;
  for (auto& rec : manifest_["stages"])
    if (rec.value("stage", "") == stage) last = &rec;
  const fs::path listing_rel = ListingPath(stage);
  // A record with output_files was written in format 3: nothing to do, and nothing digested
  // again on the skip path of every `srf run`.
  if (!last || listing_rel.empty() || last->contains("output_files") ||
      !last->contains("outputs") || !(*last)["outputs"].is_object())
    return false;
  std::map<std::string, std::string> now;
  std::string listing;
  DigestPaths(outputs, &now, nullptr, &listing);
  if (nlohmann::json(now) == (*last)["outputs"]) return false;
  const auto& old = (*last)["outputs"].get_ref<const nlohmann::json::object_t&>();
  // Every entry now must be what the old record says: a file with its recorded digest, a folder
  // with exactly the files the old record listed below it, with their digests; and every old
  // entry must be one of those.
  size_t covered = 0;
  for (const auto& [key, digest] : now) {
    if (key.back() != '/') {
      const auto it = old.find(key);
      if (it == old.end() || it->second != digest) return false;
      ++covered;
      continue;
    }
    std::vector<std::string> files, digests;
    for (auto it = old.lower_bound(key); it != old.end() && it->first.starts_with(key); ++it) {
      if (!it->second.is_string()) return false;
      files.push_back(it->first);
      digests.push_back(it->second.get<std::string>());
    }
    if (FolderDigest(files, digests) != digest) return false;
    covered += files.size();
  }
  if (covered != old.size()) return false;
  if (!listing.empty()) WriteFileAtomic(root_ / listing_rel, listing);
  (*last)["output_files"] = CountOutputFiles(now, listing);
  (*last)["outputs"] = now;
  manifest_["format_version"] = kScanFormatVersion;
  Save();
  return true;
}

void ScanFolder::FinishStage(StageRecord r, const std::vector<std::string>& outputs,
                             const std::string& status) {
  const fs::path listing_rel = ListingPath(r.stage);
  if (listing_rel.empty())
    throw RuntimeError(
        fmt::format("stage \"{}\": expected a name of lower-case letters, digits, "
                    "'-' and '_'",
                    r.stage));
  std::string listing;
  DigestPaths(outputs, &r.outputs, nullptr, &listing);
  const int64_t output_files = CountOutputFiles(r.outputs, listing);
  r.status = status;
  // The files of the output folders, in sha256sum's format, before the record that names their
  // folders' digests.
  const fs::path listing_file = root_ / listing_rel;
  if (!listing.empty())
    WriteFileAtomic(listing_file, listing);
  else if (fs::exists(listing_file))
    fs::remove(listing_file);
  manifest_["format_version"] = kScanFormatVersion;  // an older scan is version 3 from here
  r.seconds = SteadySeconds() - r.start_steady;
  nlohmann::json rec = {{"stage", r.stage},
                        {"options", r.options},
                        {"inputs", r.inputs},
                        {"outputs", r.outputs},
                        {"status", r.status},
                        {"started_utc", r.started_utc},
                        {"seconds", r.seconds},
                        {"tool_version", fmt::format("{} ({})", kVersion, kGitRevision)},
                        {"output_files", output_files}};
  // One record per stage: the latest run replaces the previous one.
  auto& stages = manifest_["stages"];
  for (auto it = stages.begin(); it != stages.end();) {
    if (it->value("stage", "") == r.stage)
      it = stages.erase(it);
    else
      ++it;
  }
  stages.push_back(std::move(rec));
  Save();
}

void ScanFolder::Save() const {
  WriteJsonAtomic(root_ / layout::kManifest, manifest_, 2);
  if (digests_) digests_->Save(root_);
}

ScanLock::ScanLock(const fs::path& root) {
  const fs::path p = root / layout::kLock;
  fd_ = ::open(p.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0)
    throw RuntimeError(
        fmt::format("{}: cannot open lock file: {}", p.string(), std::strerror(errno)));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    char buf[32] = {0};
    const ssize_t n = ::pread(fd_, buf, sizeof buf - 1, 0);
    ::close(fd_);
    fd_ = -1;
    throw RuntimeError(fmt::format("{}: another srf process (pid {}) is writing this scan",
                                   root.string(), n > 0 ? std::string(buf, size_t(n)) : "?"));
  }
  const std::string pid = std::to_string(::getpid());
  if (::ftruncate(fd_, 0) == 0) {
    [[maybe_unused]] ssize_t w = ::pwrite(fd_, pid.data(), pid.size(), 0);
  }
}

ScanLock::~ScanLock() {
  if (fd_ >= 0) {
    ::flock(fd_, LOCK_UN);
    ::close(fd_);
  }
}

}  // namespace srf
