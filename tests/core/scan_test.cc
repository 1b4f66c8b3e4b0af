#include "core/scan.h"

#include <sys/wait.h>
#include <unistd.h>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/error.h"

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
  EXPECT_EQ(again.manifest()["stages"][0]["outputs"].begin().key(), "hull/surfels.ply");

  // A record made by another version of srf is stale, unless the caller accepts any tool.
  WriteFileAtomic(scan.Path("calib/rig.json"), "{}");
  auto m = nlohmann::json::parse(ReadFile(scan.Path("scan.json")));
  m["stages"][0]["tool_version"] = "0.0.0 (git 0000000)";
  WriteFileAtomic(scan.Path("scan.json"), m.dump());
  ScanFolder older = ScanFolder::Open(dir_);
  EXPECT_FALSE(older.IsUpToDate(older.BeginStage("build", opts, {"calib"})));
  EXPECT_TRUE(older.IsUpToDate(older.BeginStage("build", opts, {"calib"}), /*same_tool=*/false));
}

TEST_F(ScanTest, CreateRefusesNonEmptyAndOpenRejectsBadManifest) {
  fs::create_directories(dir_);
  WriteFileAtomic(dir_ / "precious.txt", "keep me");
  EXPECT_THROW(ScanFolder::Create(dir_), InputError);
  EXPECT_EQ(ReadFile(dir_ / "precious.txt"), "keep me");
  EXPECT_THROW(ScanFolder::Open(dir_), InputError);
  WriteFileAtomic(dir_ / "scan.json", "{not json");
  EXPECT_THROW(ScanFolder::Open(dir_), InputError);
  WriteFileAtomic(dir_ / "scan.json",
                  R"({"format": "srfkit-scan", "format_version": 99, "stages": []})");
  try {
    ScanFolder::Open(dir_);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("format_version"), std::string::npos);
  }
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

}  // namespace
}  // namespace srf
