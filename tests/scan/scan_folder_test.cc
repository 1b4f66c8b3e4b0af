#include "scan/scan_folder.h"

#include <sys/wait.h>
#include <unistd.h>

#include <fstream>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/error.h"
#include "core/process.h"
#include "core/version.h"
#include "scan/layout.h"

namespace srf {
namespace {

class ScanTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / fmt::format("srf_scan_test_{}", ::getpid());
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(ScanTest, CreateOpenAndStageUpToDate) {
  ScanFolder scan = ScanFolder::Create(dir_);
  WriteFileAtomic(scan.Path("calib/rig.json"), "{}");
  const nlohmann::json opts = {{"depth", 8}};
  StageRecord r = scan.BeginStage("build", opts, {"calib"});
  EXPECT_FALSE(scan.IsUpToDate(r));
  WriteFileAtomic(scan.Path("hull/surfels.ply"), "ply...");
  scan.FinishStage(r, {"hull"});

  ScanFolder again = ScanFolder::Open(dir_);
  EXPECT_TRUE(again.IsUpToDate(again.BeginStage("build", opts, {"calib"})));
  // Changed options, changed input, damaged output: each makes the stage stale.
  EXPECT_FALSE(again.IsUpToDate(again.BeginStage("build", {{"depth", 9}}, {"calib"})));
  WriteFileAtomic(scan.Path("hull/surfels.ply"), "damaged");
  EXPECT_FALSE(again.IsUpToDate(again.BeginStage("build", opts, {"calib"})));
  WriteFileAtomic(scan.Path("hull/surfels.ply"), "ply...");
  EXPECT_TRUE(again.IsUpToDate(again.BeginStage("build", opts, {"calib"})));
  WriteFileAtomic(scan.Path("calib/rig.json"), "{\"changed\": 1}");
  EXPECT_FALSE(again.IsUpToDate(again.BeginStage("build", opts, {"calib"})));
  EXPECT_EQ(again.manifest()["stages"].size(), 1u);
  // The output folder is one entry; its files are in the stage's listing.
  EXPECT_EQ(again.manifest()["stages"][0]["outputs"].begin().key(), "hull/");
  EXPECT_EQ(ReadFile(scan.Path("listings/build.sha256")),
            Sha256Hex("ply...") + "  hull/surfels.ply\n");

  // A record made by another version of srf is stale, unless the caller accepts any tool.
  WriteFileAtomic(scan.Path("calib/rig.json"), "{}");
  auto m = nlohmann::json::parse(ReadFile(scan.Path(layout::kManifest)));
  m["stages"][0]["tool_version"] = "0.0.0 (git 0000000)";
  WriteFileAtomic(scan.Path(layout::kManifest), m.dump());
  ScanFolder older = ScanFolder::Open(dir_);
  EXPECT_FALSE(older.IsUpToDate(older.BeginStage("build", opts, {"calib"})));
  EXPECT_TRUE(older.IsUpToDate(older.BeginStage("build", opts, {"calib"}), /*same_tool=*/false));
}

// An input folder is recorded as one entry, "<folder>/", the digest of its listing: the one
// coreutils' sha256sum makes from its files (a judge independent of FolderDigest).
TEST_F(ScanTest, AnInputFolderIsOneDigestOfItsListingAsSha256sumPrintsIt) {
  ScanFolder scan = ScanFolder::Create(dir_);
  WriteFileAtomic(scan.Path("calib/rig.json"), "{}");
  WriteFileAtomic(scan.Path("hdr/cam0/s000_l00.exr"), "a");
  WriteFileAtomic(scan.Path("hdr/cam0/s000_l01.exr"), "b");
  WriteFileAtomic(scan.Path("hdr/cam1/s000_l00.exr"), "c");
  WriteFileAtomic(scan.Path("hdr/cam1/s000_l00.exr.tmp.1.0"), "a temporary, not listed");
  const std::vector<std::string> inputs = {"calib/rig.json", "hdr", "background"};
  StageRecord r = scan.BeginStage("build-silhouettes", {}, inputs);
  ASSERT_EQ(r.inputs.size(), 3u);
  EXPECT_EQ(r.inputs.at("calib/rig.json"), Sha256Hex("{}"));
  EXPECT_EQ(r.inputs.at("background"), "missing");
  const ProcessResult listing =
      RunProcess({"sh", "-c",
                  fmt::format("cd '{}' && find hdr -type f ! -name '*.tmp.*' | LC_ALL=C sort | "
                              "xargs sha256sum | sha256sum",
                              dir_.string())},
                 "coreutils");
  ASSERT_EQ(listing.exit_code, 0) << listing.output;
  EXPECT_EQ(r.inputs.at("hdr/"), listing.output.substr(0, 64));
  scan.FinishStage(r, {});

  ScanFolder again = ScanFolder::Open(dir_);
  EXPECT_EQ(again.manifest()["format_version"], kScanFormatVersion);
  EXPECT_EQ(again.manifest()["stages"][0]["inputs"].size(), 3u);
  const auto up_to_date = [&] {
    return again.IsUpToDate(again.BeginStage("build-silhouettes", {}, inputs));
  };
  EXPECT_TRUE(up_to_date());
  // A file added below the folder, one changed, one renamed: each makes the stage stale.
  WriteFileAtomic(scan.Path("hdr/cam1/s000_l01.exr"), "d");
  EXPECT_FALSE(up_to_date());
  fs::remove(scan.Path("hdr/cam1/s000_l01.exr"));
  EXPECT_TRUE(up_to_date());
  WriteFileAtomic(scan.Path("hdr/cam0/s000_l01.exr"), "B");
  EXPECT_FALSE(up_to_date());
  WriteFileAtomic(scan.Path("hdr/cam0/s000_l01.exr"), "b");
  EXPECT_TRUE(up_to_date());
  fs::rename(scan.Path("hdr/cam1/s000_l00.exr"), scan.Path("hdr/cam1/s000_l02.exr"));
  EXPECT_FALSE(up_to_date());
}

// A version 1 scan (every file of an input folder recorded) opens; its stages with folder inputs
// run again once, and the scan is of the current version from its next record.
TEST_F(ScanTest, AVersion1ScanOpensAndBecomesTheCurrentVersion) {
  ScanFolder::Create(dir_);
  WriteFileAtomic(dir_ / "hdr/a.exr", "a");
  WriteFileAtomic(dir_ / "calib/rig.json", "{}");
  const nlohmann::json v1 = {
      {"format", "srfkit-scan"},
      {"format_version", 1},
      {"stages",
       {{{"stage", "build-hull"},
         {"options", nlohmann::json::object()},
         {"inputs", {{"calib/rig.json", Sha256Hex("{}")}, {"hdr/a.exr", Sha256Hex("a")}}},
         {"outputs", nlohmann::json::object()},
         {"status", "ok"},
         {"tool_version", fmt::format("{} ({})", kVersion, kGitRevision)}}}}};
  WriteFileAtomic(dir_ / layout::kManifest, v1.dump(2));
  ScanFolder scan = ScanFolder::Open(dir_);
  EXPECT_EQ(scan.manifest()["format_version"], 1);
  const StageRecord r =
      scan.BeginStage("build-hull", nlohmann::json::object(), {"calib/rig.json", "hdr"});
  EXPECT_FALSE(scan.IsUpToDate(r));
  scan.FinishStage(r, {});
  EXPECT_EQ(ScanFolder::Open(dir_).manifest()["format_version"], kScanFormatVersion);
  EXPECT_TRUE(ScanFolder::Open(dir_).IsUpToDate(r));
}

// An output folder is recorded as one entry, "<folder>/", the digest of its listing, and the
// listing itself is the stage's file under listings/, which coreutils' sha256sum checks.
TEST_F(ScanTest, AnOutputFolderIsOneDigestWithItsFilesInTheStagesListing) {
  ScanFolder scan = ScanFolder::Create(dir_);
  WriteFileAtomic(scan.Path("rig.yaml"), "rig");
  WriteFileAtomic(scan.Path("hdr/cam0/s000_l00.exr"), "a");
  WriteFileAtomic(scan.Path("hdr/cam0/s000_l01.exr"), "b");
  WriteFileAtomic(scan.Path("hdr/cam1/s000_l00.exr"), "c");
  WriteFileAtomic(scan.Path("journal.jsonl"), "{}\n");
  StageRecord r = scan.BeginStage("acquire", {}, {"rig.yaml"});
  scan.FinishStage(r, {"hdr", "journal.jsonl", "targets"});
  const ProcessResult folder =
      RunProcess({"sh", "-c",
                  fmt::format("cd '{}' && find hdr -type f | LC_ALL=C sort | xargs sha256sum | "
                              "sha256sum && sha256sum -c --quiet listings/acquire.sha256",
                              dir_.string())},
                 "coreutils");
  ASSERT_EQ(folder.exit_code, 0) << folder.output;
  ScanFolder again = ScanFolder::Open(dir_);
  const nlohmann::json& rec = again.manifest()["stages"][0];
  EXPECT_EQ(rec["outputs"], nlohmann::json({{"hdr/", folder.output.substr(0, 64)},
                                            {"journal.jsonl", Sha256Hex("{}\n")},
                                            {"targets", "missing"}}));
  EXPECT_EQ(OutputFiles(rec), 4);
  const OutputListing listing = again.ReadListing(rec);
  EXPECT_EQ(listing.problem, "");
  ASSERT_EQ(listing.files.at("hdr/").size(), 3u);
  EXPECT_EQ(listing.files.at("hdr/")[2].first, "hdr/cam1/s000_l00.exr");
  EXPECT_EQ(listing.files.at("hdr/")[2].second.Hex(), Sha256Hex("c"));

  const auto up_to_date = [&] {
    return again.IsUpToDate(again.BeginStage("acquire", {}, {"rig.yaml"}));
  };
  EXPECT_TRUE(up_to_date());
  // A file added below an output folder, one changed, one removed: each makes the stage stale.
  WriteFileAtomic(scan.Path("hdr/cam1/s000_l01.exr"), "d");
  EXPECT_FALSE(up_to_date());
  fs::remove(scan.Path("hdr/cam1/s000_l01.exr"));
  EXPECT_TRUE(up_to_date());
  WriteFileAtomic(scan.Path("hdr/cam0/s000_l01.exr"), "B");
  EXPECT_FALSE(up_to_date());
  WriteFileAtomic(scan.Path("hdr/cam0/s000_l01.exr"), "b");
  EXPECT_TRUE(up_to_date());
  WriteFileAtomic(scan.Path("targets/t.exr"), "t");  // recorded missing, now present
  EXPECT_FALSE(up_to_date());
  fs::remove_all(scan.Path("targets"));
  EXPECT_TRUE(up_to_date());

  // The listing is outside input: each way it can be wrong leaves the folder's files unnamed.
  const std::string good = ReadFile(scan.Path("listings/acquire.sha256"));
  std::string edited = good;
  edited[0] = edited[0] == '0' ? '1' : '0';
  for (const std::string& bad : {edited, good.substr(0, good.size() - 1), good + "zz  hdr/x\n",
                                 good + std::string(64, 'a') + "  hdr/../../etc/passwd\n",
                                 good + std::string(64, 'a') + "  /etc/passwd\n",
                                 std::string(64, 'a') + " hdr/x\n", std::string("")}) {
    WriteFileAtomic(scan.Path("listings/acquire.sha256"), bad);
    const OutputListing l = again.ReadListing(rec);
    EXPECT_NE(l.problem, "") << bad;
    EXPECT_EQ(l.unnamed, std::vector<std::string>{"hdr/"}) << bad;
    EXPECT_TRUE(l.files.empty()) << bad;
  }
  fs::remove(scan.Path("listings/acquire.sha256"));
  EXPECT_NE(again.ReadListing(rec).problem.find("missing"), std::string::npos);
  EXPECT_TRUE(up_to_date());  // the listing names files; the record alone decides staleness

  // A version 2 record, every output file listed in scan.json, is still checked file by file.
  auto m = nlohmann::json::parse(ReadFile(scan.Path(layout::kManifest)));
  m["format_version"] = 2;
  m["stages"][0]["outputs"] = {{"hdr/cam0/s000_l00.exr", Sha256Hex("a")},
                               {"journal.jsonl", Sha256Hex("{}\n")}};
  WriteFileAtomic(scan.Path(layout::kManifest), m.dump());
  ScanFolder v2 = ScanFolder::Open(dir_);
  EXPECT_TRUE(v2.IsUpToDate(v2.BeginStage("acquire", {}, {"rig.yaml"})));
  WriteFileAtomic(scan.Path("hdr/cam0/s000_l00.exr"), "A");
  EXPECT_FALSE(v2.IsUpToDate(v2.BeginStage("acquire", {}, {"rig.yaml"})));
}

// A capture recorded by an older srf (format 2: every output file in scan.json) is recorded
// again in the current form, only where its files are exactly those the old record listed.
TEST_F(ScanTest, AnOlderRecordsOutputsAreRecordedAgainAsFolders) {
  ScanFolder created = ScanFolder::Create(dir_);
  WriteFileAtomic(dir_ / "hdr/cam0/a.exr", "a");
  WriteFileAtomic(dir_ / "hdr/cam1/b.exr", "b");
  WriteFileAtomic(dir_ / "journal.jsonl", "j");
  auto m = nlohmann::json::parse(ReadFile(dir_ / layout::kManifest));
  m["format_version"] = 2;
  m["stages"] = {{{"stage", "acquire"},
                  {"options", nlohmann::json::object()},
                  {"inputs", nlohmann::json::object()},
                  {"outputs",
                   {{"hdr/cam0/a.exr", Sha256Hex("a")},
                    {"hdr/cam1/b.exr", Sha256Hex("b")},
                    {"journal.jsonl", Sha256Hex("j")},
                    {"targets", "missing"}}},
                  {"status", "ok"},
                  {"started_utc", "2026-01-01T00:00:00Z"},
                  {"seconds", 12.5}}};
  WriteFileAtomic(dir_ / layout::kManifest, m.dump());
  const std::vector<std::string> outputs = {"journal.jsonl", "targets", "hdr"};
  {  // A file below the folder that the old record does not list: left as it is.
    WriteFileAtomic(dir_ / "hdr/cam1/c.exr", "c");
    ScanFolder scan = ScanFolder::Open(dir_);
    EXPECT_FALSE(scan.UpgradeOutputs("acquire", outputs));
    fs::remove(dir_ / "hdr/cam1/c.exr");
  }
  {  // An old entry that the outputs named now do not cover: left as it is.
    ScanFolder scan = ScanFolder::Open(dir_);
    EXPECT_FALSE(scan.UpgradeOutputs("acquire", {"journal.jsonl", "hdr"}));
  }
  ScanFolder scan = ScanFolder::Open(dir_);
  EXPECT_TRUE(scan.UpgradeOutputs("acquire", outputs));
  EXPECT_FALSE(scan.UpgradeOutputs("acquire", outputs));  // already current
  const ScanFolder again = ScanFolder::Open(dir_);
  EXPECT_EQ(again.manifest()["format_version"], kScanFormatVersion);
  const nlohmann::json& rec = again.manifest()["stages"][0];
  EXPECT_EQ(rec["outputs"].size(), 3u);
  EXPECT_TRUE(rec["outputs"].contains("hdr/"));
  EXPECT_EQ(rec["started_utc"], "2026-01-01T00:00:00Z");
  EXPECT_EQ(rec["seconds"], 12.5);
  EXPECT_EQ(OutputFiles(rec), 3);
  EXPECT_EQ(ReadFile(dir_ / "listings/acquire.sha256"),
            Sha256Hex("a") + "  hdr/cam0/a.exr\n" + Sha256Hex("b") + "  hdr/cam1/b.exr\n");
  EXPECT_TRUE(again.IsUpToDate(again.BeginStage("acquire", nlohmann::json::object(), {}),
                               /*same_tool=*/false));
}

TEST_F(ScanTest, CreateRefusesNonEmptyAndOpenRejectsBadManifest) {
  fs::create_directories(dir_);
  WriteFileAtomic(dir_ / "precious.txt", "keep me");
  EXPECT_THROW(ScanFolder::Create(dir_), InputError);
  EXPECT_EQ(ReadFile(dir_ / "precious.txt"), "keep me");
  EXPECT_THROW(ScanFolder::Open(dir_), InputError);
  WriteFileAtomic(dir_ / layout::kManifest, "{not json");
  EXPECT_THROW(ScanFolder::Open(dir_), InputError);
  WriteFileAtomic(dir_ / layout::kManifest,
                  R"({"format": "srfkit-scan", "format_version": 99, "stages": []})");
  try {
    ScanFolder::Open(dir_);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("format_version"), std::string::npos);
  }
}

// A hostile scan.json: each path a stage record names must stay inside the scan folder, so that no
// stage and no `srf verify` reads (or digests) a file elsewhere. Each bad entry is one InputError
// naming scan.json, the stage and the entry.
TEST_F(ScanTest, OpenRejectsRecordedPathsOutsideTheScan) {
  const fs::path outside = dir_.string() + "_outside";
  fs::remove_all(outside);
  fs::create_directories(outside / "folder");
  WriteFileAtomic(outside / "outside.txt", "not the scan's");
  WriteFileAtomic(outside / "folder/v000.exr", "not the scan's either");
  ScanFolder::Create(dir_);
  WriteFileAtomic(dir_ / "hull/hull.ply", "ply");
  auto manifest = [&](const std::string& key, const nlohmann::json& files) {
    nlohmann::json m = {{"format", "srfkit-scan"},
                        {"format_version", 1},
                        {"stages",
                         {{{"stage", "sim-truth"}, {"outputs", {{"rig.yaml", "missing"}}}},
                          {{"stage", "build-hull"}, {key, files}}}}};
    WriteFileAtomic(dir_ / layout::kManifest, m.dump(2));
  };
  auto rejected = [&](const std::string& key, const std::string& entry, const std::string& why) {
    manifest(key, {{entry, "0"}});
    try {
      ScanFolder::Open(dir_);
      ADD_FAILURE() << entry << " accepted";
    } catch (const InputError& e) {
      const std::string msg = e.what();
      EXPECT_EQ(e.file(), (dir_ / layout::kManifest).string());
      EXPECT_NE(msg.find("stage \"build-hull\": " + key + ": \"" + entry + "\""), std::string::npos)
          << msg;
      EXPECT_NE(msg.find("expected a path inside the scan folder, got " + why), std::string::npos)
          << msg;
    }
  };
  rejected("outputs", "/etc/hostname", "an absolute path");
  rejected("inputs", "/etc/hostname", "an absolute path");
  rejected("outputs", "../../outside.txt", "a path that leaves it through \"..\"");
  rejected("outputs", "hull/../../" + outside.filename().string() + "/outside.txt",
           "a path that leaves it through \"..\"");
  rejected("inputs", "", "an empty path");
  // An input folder's own path, "<folder>/", is checked alike.
  rejected("inputs", "/etc/", "an absolute path");
  rejected("inputs", "/", "an absolute path");
  rejected("inputs", "../../x/", "a path that leaves it through \"..\"");
  // Through symbolic links inside the scan: to a file, and a folder, outside it.
  fs::create_symlink(outside / "outside.txt", dir_ / "hull/linked.ply");
  rejected("outputs", "hull/linked.ply", "a path whose symbolic link leads to");
  fs::create_directory_symlink(outside / "folder", dir_ / "hdr");
  rejected("inputs", "hdr/v000.exr", "a path whose symbolic link leads to");
  rejected("inputs", "hdr/not_there.exr", "a path whose symbolic link leads to");
  rejected("inputs", "hdr/", "a path whose symbolic link leads to");
  // Paths inside are fine: a ".." that stays inside, a link to a file inside, a missing file.
  fs::create_symlink(dir_ / "hull/hull.ply", dir_ / "hull/alias.ply");
  manifest("outputs", {{"hull/masks/../hull.ply", "0"}, {"hull/alias.ply", "0"}, {"srf/x", "0"}});
  EXPECT_NO_THROW(ScanFolder::Open(dir_));
  // Not an object of strings.
  manifest("outputs", {{"hull/hull.ply", 7}});
  EXPECT_THROW(ScanFolder::Open(dir_), InputError);
  manifest("outputs", nlohmann::json::array({"hull/hull.ply"}));
  EXPECT_THROW(ScanFolder::Open(dir_), InputError);
  fs::remove_all(outside);
}

TEST_F(ScanTest, LockExcludesSecondProcess) {
  ScanFolder::Create(dir_);
  ScanLock lock(dir_);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    try {
      ScanLock second(dir_);
      _exit(0);
    } catch (const RuntimeError&) {
      _exit(7);
    }
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  EXPECT_EQ(WEXITSTATUS(status), 7) << "a second process took the scan lock";
}

// A process that has exited: its id names no running process (until the kernel reuses it).
pid_t DeadPid() {
  const pid_t pid = ::fork();
  if (pid == 0) _exit(0);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return pid;
}

// A stage's run removes the temporaries a killed run of it left beside its outputs (SQLite's hot
// journal rule): those of a writer that no longer runs, not those of a running one (a shard still
// writing, or this process), nor another stage's.
TEST_F(ScanTest, BeginStageRemovesTheTemporariesAKilledRunOfItLeft) {
  ScanFolder scan = ScanFolder::Create(dir_);
  WriteFileAtomic(scan.Path("srf/reflectance.srfr"), "reflectance");
  WriteFileAtomic(scan.Path("hull/hull.ply"), "ply");
  scan.FinishStage(scan.BeginStage("build-hull", {}, {}), {"hull/hull.ply"});
  scan.FinishStage(scan.BeginStage("build-reflectance", {}, {}), {"srf/reflectance.srfr"});
  const pid_t dead = DeadPid();
  const std::string killed = fmt::format("srf/reflectance.srfr.tmp.{}.3", dead);
  const std::string running = fmt::format("srf/reflectance.srfr.tmp.{}.0", ::getpid());
  const std::string other = fmt::format("hull/hull.ply.tmp.{}.1", dead);
  for (const std::string& t : {killed, running, other}) {
    std::ofstream(scan.Path(t)) << "partial";
  }
  const std::string before = ReadFile(scan.Path(layout::kManifest));
  scan.BeginStage("build-reflectance", {}, {});
  EXPECT_FALSE(fs::exists(scan.Path(killed)));
  EXPECT_TRUE(fs::exists(scan.Path(running)));
  EXPECT_TRUE(fs::exists(scan.Path(other)));
  EXPECT_EQ(ReadFile(scan.Path("srf/reflectance.srfr")), "reflectance");
  EXPECT_EQ(ReadFile(scan.Path(layout::kManifest)), before);
}

}  // namespace
}  // namespace srf
