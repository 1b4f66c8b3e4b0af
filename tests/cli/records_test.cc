// What srf prints about a scan's records and what it leaves in them: stage listings in pipeline
// order, verify's messages, a run that changed nothing, hints that can be pasted, the exposure a
// render picked, the warps of an animation file for the simulator.

#include <unistd.h>

#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "acquire/plan.h"
#include "core/fs.h"
#include "core/image.h"
#include "core/options.h"
#include "render/render_stage.h"
#include "scan/layout.h"
#include "scan/scan_folder.h"
#include "tests/cli/run_srf.h"
#include "tests/cli/temp_dir.h"
#include "tests/render/sim_scan_fixture.h"

namespace srf {
namespace {

using testing::Srf;
using testing::TempDir;

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  size_t pos = 0;
  while (pos < text.size()) {
    const size_t end = text.find('\n', pos);
    out.push_back(text.substr(pos, end == std::string::npos ? std::string::npos : end - pos));
    if (end == std::string::npos) break;
    pos = end + 1;
  }
  return out;
}

// A scan whose stages were recorded out of pipeline order (render, then acquire rerun, then a
// build step), with different numbers of inputs.
ScanFolder ScanWithRecordsOutOfOrder(const fs::path& root) {
  ScanFolder scan = ScanFolder::Create(root);
  WriteFileAtomic(scan.Path(layout::kRig), ReadFile(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml"));
  for (int i = 0; i < 12; ++i)
    WriteFileAtomic(scan.Path(fmt::format("hull/masks/f{}.png", i)), "m");
  WriteFileAtomic(scan.Path("render/orbit/frame_00000.png"), "frame");
  scan.FinishStage(scan.BeginStage("render", {}, {"hull/masks"}), {"render/orbit"});
  scan.FinishStage(
      scan.BeginStage("acquire", OptionsToJson(acquire::CaptureOptions{}), {layout::kRig}), {});
  scan.FinishStage(scan.BeginStage("build-silhouettes", {}, {layout::kRig}), {"hull/masks"});
  return scan;
}

TEST(CliRecords, ScanInfoListsStagesInPipelineOrderInAlignedColumns) {
  TempDir dir("info");
  ScanWithRecordsOutOfOrder(dir.path / "scan");
  const auto r = Srf(fmt::format("scan info {}", (dir.path / "scan").string()));
  ASSERT_EQ(r.code, 0) << r.out;
  std::vector<std::string> rows;
  for (const std::string& line : Lines(r.out))
    if (line.find(" outputs") != std::string::npos) rows.push_back(line);
  ASSERT_EQ(rows.size(), 3u) << r.out;
  EXPECT_EQ(rows[0].rfind("  acquire ", 0), 0u) << r.out;
  EXPECT_EQ(rows[1].rfind("  build-silhouettes ", 0), 0u) << r.out;
  EXPECT_EQ(rows[2].rfind("  render ", 0), 0u) << r.out;
  for (const char* column : {" ok ", " s ", " inputs,", " outputs"})
    for (const std::string& row : rows)
      EXPECT_EQ(row.find(column), rows[0].find(column)) << column << " shifts:\n" << r.out;
}

TEST(CliRecords, ReportListsStagesInPipelineOrderAndHintsTheScanAsTyped) {
  TempDir dir("report");
  const fs::path root = dir.path / "scan";
  ScanWithRecordsOutOfOrder(root);
  const auto r = Srf(fmt::format("report {}", root.string()));
  ASSERT_EQ(r.code, 0) << r.out;
  const std::string html = ReadFile(root / layout::kReportPage);
  const size_t acquire = html.find("<td>acquire</td>"), render = html.find("<td>render</td>");
  ASSERT_NE(acquire, std::string::npos);
  EXPECT_LT(acquire, render);
  // Pasted from any folder, the hint runs on this scan.
  EXPECT_NE(html.find(fmt::format("srf calibrate {}", root.string())), std::string::npos);
}

// A file changed under a stage names the stage and the command that reruns it; one problem is one.
TEST(CliRecords, VerifyNamesTheStageToRerunAndCountsOneProblem) {
  TempDir dir("verify");
  const fs::path root = dir.path / "scan";
  ScanWithRecordsOutOfOrder(root);
  WriteFileAtomic(root / "hull/masks/f3.png", "changed");
  const auto r = Srf(fmt::format("verify {}", root.string()));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find(fmt::format("hull/masks/f3.png: changed since build-silhouettes ran "
                                   "(its SHA-256 differs from the one recorded); rerun "
                                   "build-silhouettes: srf build {} --force",
                                   root.string())),
            std::string::npos)
      << r.out;
  EXPECT_EQ(r.out.find("damaged"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("verified, 1 problem\n"), std::string::npos) << r.out;
}

// An input folder is recorded as one listing digest: a file that no stage wrote, added below a
// folder a stage read, names the folder and the stage that read it.
TEST(CliRecords, VerifyNamesAnInputFolderThatChangedSinceItsReaderRan) {
  TempDir dir("verify_folder");
  const fs::path root = dir.path / "scan";
  ScanWithRecordsOutOfOrder(root);
  WriteFileAtomic(root / "hull/masks/f99.png", "not written by a stage");
  const auto r = Srf(fmt::format("verify {}", root.string()));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find(fmt::format("hull/masks/: changed since render ran (a file below it was "
                                   "added, removed or changed); rerun render: srf render {} "
                                   "--anim ANIM --force",
                                   root.string())),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("verified, 1 problem\n"), std::string::npos) << r.out;
}

// The files of an output folder are named through the stage's listing; a listing that is not of
// the record (edited here) is itself a problem, and the folder is then checked as one digest.
TEST(CliRecords, VerifyReportsADamagedListingAndStillChecksItsFolder) {
  TempDir dir("verify_listing");
  const fs::path root = dir.path / "scan";
  ScanWithRecordsOutOfOrder(root);
  const fs::path listing = root / layout::Listing("build-silhouettes");
  ASSERT_TRUE(fs::exists(listing));
  EXPECT_EQ(Srf(fmt::format("verify {}", root.string())).code, 0);
  std::string text = ReadFile(listing);
  text[0] = text[0] == '0' ? '1' : '0';
  WriteFileAtomic(listing, text);
  auto r = Srf(fmt::format("verify {}", root.string()));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("listings/build-silhouettes.sha256: its files below hull/masks/ are not "
                       "those scan.json records; rerun build-silhouettes"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("verified, 1 problem\n"), std::string::npos) << r.out;
  WriteFileAtomic(root / "hull/masks/f3.png", "changed");
  r = Srf(fmt::format("verify {}", root.string()));
  EXPECT_NE(r.out.find("hull/masks/: changed since build-silhouettes ran (a file below it was "
                       "added, removed or changed)"),
            std::string::npos)
      << r.out;
}

// A temporary file of a killed writer is a warning (the real file is intact, the scan verifies),
// naming the stage whose next run removes it.
TEST(CliRecords, VerifyListsTheTemporaryFileAKilledStageLeft) {
  TempDir dir("verify_tmp");
  const fs::path root = dir.path / "scan";
  ScanWithRecordsOutOfOrder(root);
  const pid_t pid = ::fork();
  if (pid == 0) _exit(0);
  int status = 0;
  ::waitpid(pid, &status, 0);  // a process that no longer runs
  const std::string left = fmt::format("hull/masks/f3.png.tmp.{}.0", pid);
  std::ofstream(root / left) << "partial";
  const auto r = Srf(fmt::format("verify {}", root.string()));
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find(fmt::format("warning: {}: a temporary file left by a killed run of "
                                   "build-silhouettes (pid {}); its next run removes it",
                                   left, pid)),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("all intact; 1 warning\n"), std::string::npos) << r.out;
}

// srf run with every stage skipped does not say it wrote the report.
TEST(CliRecords, RunWithEveryStageSkippedSaysTheReportIsUpToDate) {
  TempDir dir("run");
  const fs::path root = dir.path / "scan";
  ScanWithRecordsOutOfOrder(root);
  const std::string run = fmt::format("run --rig {} --out {} --to acquire",
                                      (root / layout::kRig).string(), root.string());
  const auto first = Srf(run);
  ASSERT_EQ(first.code, 0) << first.out;
  ASSERT_TRUE(fs::exists(root / layout::kReportPage));
  const std::string page = ReadFile(root / layout::kReportPage);
  const auto second = Srf(run);
  ASSERT_EQ(second.code, 0) << second.out;
  EXPECT_NE(second.out.find(fmt::format("report:        {} (up to date: no stage ran)",
                                        (root / layout::kReportPage).string())),
            std::string::npos)
      << second.out;
  EXPECT_EQ(ReadFile(root / layout::kReportPage), page);
}

// `--warp` takes an animation file's warps (fig17.yaml: a camera, lights and warps).
TEST(CliRecords, SimRenderTakesTheWarpsOfAnAnimationFile) {
  TempDir dir("sim_warp");
  const std::string rig = SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml";
  const std::string base = fmt::format("sim render --rig {} --view cam2:3 --lamp 9 --spp 1", rig);
  ASSERT_EQ(Srf(fmt::format("{} --out {}", base, (dir.path / "rest.exr").string())).code, 0);
  const auto r = Srf(fmt::format("{} --warp {}/configs/anims/fig17.yaml --time 0.5 --out {}", base,
                                 SRF_SOURCE_DIR, (dir.path / "bent.exr").string()));
  ASSERT_EQ(r.code, 0) << r.out;
  const Image rest = ReadExr(dir.path / "rest.exr"), bent = ReadExr(dir.path / "bent.exr");
  ASSERT_EQ(rest.data.size(), bent.data.size());
  int changed = 0;
  for (size_t i = 0; i < bent.data.size(); ++i)
    changed += std::abs(bent.data[i] - rest.data[i]) > 1e-3f;
  EXPECT_GT(changed, 500);
  // An animation file without warps says what it expected.
  const fs::path still = dir.path / "still.yaml";
  WriteFileAtomic(still, "fps: 4\nframes: 2\n");
  const auto none = Srf(
      fmt::format("{} --warp {} --out {}", base, still.string(), (dir.path / "none.exr").string()));
  EXPECT_EQ(none.code, 2) << none.out;
  EXPECT_NE(none.out.find("warps"), std::string::npos) << none.out;
  EXPECT_FALSE(fs::exists(dir.path / "none.exr"));
}

// A render job without --exposure tone maps as the render stage does (render::AutoExposure) and
// says which exposure it picked.
TEST(CliRecords, RenderJobPicksTheAutoExposureAndSaysSo) {
  TempDir dir("render_exposure");
  const std::string yaml = render::testing::TinyRigYaml(32, 2, 3, 2, 1);
  auto world = sim::SimWorld::FromRig(ParseRig(YAML::Load(yaml), "tiny.yaml"));
  render::testing::SimScanOptions so;
  so.spacing_m = 0.006;
  const fs::path scan = dir.path / "scan";
  render::testing::WriteSimScan(*world, yaml, scan, so);
  const fs::path anim = dir.path / "spin.yaml";
  WriteFileAtomic(anim, "fps: 4\nframes: 1\ncamera: {view: 1, width: 32, height: 32}\n");
  // A captured first image on its sensor's scale (hundreds), which the truth scan lacks.
  Image first(16, 16, 3);
  for (size_t i = 0; i < first.data.size(); ++i) first.data[i] = 400.f + float(i % 7);
  WriteExr(scan / layout::HdrImage("cam0", 0, 0, 0), first);
  const double stops = render::AutoExposure(scan);
  const auto r = Srf(fmt::format("render {} --anim {} --out {}", scan.string(), anim.string(),
                                 (dir.path / "frames").string()));
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find(fmt::format("exposure {:.1f} stops (auto: ", stops)), std::string::npos)
      << r.out;
  // The PNG is the frame tone mapped at that exposure (up to the EXR's half-float rounding), not
  // at 0: the truth scan's first image sets `stops` well away from 0.
  EXPECT_GT(std::abs(stops), 0.5);
  const cv::Mat frame = ReadPng(dir.path / "frames/frame_00000.png");
  const Image exr = ReadExr(dir.path / "frames/frame_00000.exr");
  const double at_auto = cv::norm(frame, TonemapToSrgb8(exr, stops), cv::NORM_INF);
  const double at_zero = cv::norm(frame, TonemapToSrgb8(exr, 0), cv::NORM_INF);
  EXPECT_LE(at_auto, 2) << "stops " << stops;
  EXPECT_GT(at_zero, 10) << "stops " << stops;
}

}  // namespace
}  // namespace srf
