#include "bench/report.h"

#include <unistd.h>

#include <regex>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "acquire/hdr.h"
#include "core/error.h"
#include "core/process.h"
#include "scan/layout.h"
#include "scan/surfels_ply.h"
#include "sim/truth_scan.h"

namespace srf::bench {
namespace {

// A truth scan of a cut-down small rig (2 cameras, 2 steps, 1 arm position, 64 px), with a
// response curve and a few surfels, so every section but calibration's report has content.
fs::path MakeScan(const std::string& name) {
  YAML::Node root = YAML::LoadFile(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml");
  YAML::Node cams = root["cameras"];
  YAML::Node two(YAML::NodeType::Sequence);
  for (int c = 0; c < 2; ++c) {
    YAML::Node cam = YAML::Clone(cams[c]);
    cam["width"] = 64;
    cam["height"] = 64;
    YAML::Node in = cam["intrinsics"];
    in["fx"] = in["fx"].as<double>() / 4;
    if (in["fy"]) in["fy"] = in["fy"].as<double>() / 4;
    if (in["cx"]) in["cx"] = 31.5;
    if (in["cy"]) in["cy"] = 31.5;
    two.push_back(cam);
  }
  root["cameras"] = two;
  root["turntable"]["steps"] = 2;
  root["lamp_arm"]["positions"] = 1;
  const std::string text = YAML::Dump(root);
  const Rig rig = ParseRig(YAML::Load(text), "small.yaml");
  auto world = sim::SimWorld::FromRig(rig);
  const fs::path dir = fs::temp_directory_path() / fmt::format("{}_{}", name, ::getpid());
  fs::remove_all(dir);
  sim::WriteTruthScan(*world, text, dir);
  WriteFileAtomic(dir / layout::Response("cam0"),
                  acquire::ResponseToJson(acquire::ResponseCurve::Linear(4096, 3, 64, 4000)));
  SurfelSet s;
  s.Resize(50);
  for (int i = 0; i < 50; ++i) {
    s.p0.col(i) = Eigen::Vector3d(0.01 * (i % 7), 0.01 * (i % 5), 0.005 * i);
    s.SetFrame(i, Eigen::Matrix3d::Identity());
    s.radius[i] = 0.004;
    s.colour.col(i) << 200, 120, 40;
  }
  WriteSurfelsPly(dir / layout::kSurfels, s);
  return dir;
}

TEST(Report, EveryPictureOnThePageIsAFileAndMissingStagesAreNamed) {
  const fs::path scan = MakeScan("srf_report_files");
  // A flags picture beside an image (acquire writes them) is not one of the images shown.
  WriteFileAtomic(scan / layout::FlagsPng(layout::HdrStem("cam0", 0, 0, 0)),
                  ReadFile(scan / layout::kSurfels));
  const ReportSummary s = WriteReport(scan, {});
  ASSERT_TRUE(fs::exists(s.index));
  const std::string html = ReadFile(s.index);
  const std::regex img("<img src=\"([^\"]+)\"");
  int found = 0;
  for (auto it = std::sregex_iterator(html.begin(), html.end(), img); it != std::sregex_iterator();
       ++it, ++found)
    EXPECT_TRUE(fs::exists(s.index.parent_path() / (*it)[1].str())) << (*it)[1].str();
  EXPECT_EQ(found, s.pictures);
  EXPECT_GE(s.pictures, 5);  // views, lamps, backgrounds, response, surfels
  // Captions count the images a sheet chose from: 2 cameras x 2 steps x 4 lamps at most.
  const std::regex shown("(\\d+) of (\\d+) shown");
  int captions = 0;
  for (auto it = std::sregex_iterator(html.begin(), html.end(), shown);
       it != std::sregex_iterator(); ++it, ++captions)
    EXPECT_LE(std::stoi((*it)[2].str()), 16) << (*it)[0].str();
  EXPECT_GE(captions, 2);
  // This scan has no calibration report and no compressed field: the page says how to make them.
  EXPECT_NE(html.find("srf build"), std::string::npos);
  EXPECT_THROW(
      WriteReport(fs::temp_directory_path() / fmt::format("srf_no_such_scan_{}", ::getpid()), {}),
      InputError);
  fs::remove_all(scan);
}

TEST(Report, LoadsInHeadlessChromiumWithEveryPicture) {
  const std::string chromium = FindProgram("chromium");
  ASSERT_FALSE(chromium.empty()) << "chromium is missing: scripts/install-deps installs it";
  const fs::path scan = MakeScan("srf_report_chromium");
  const ReportSummary s = WriteReport(scan, {});
  const fs::path profile =
      fs::temp_directory_path() / fmt::format("srf_report_chromium_profile_{}", ::getpid());
  fs::remove_all(profile);
  const ProcessResult r = RunProcess(
      {"chromium", "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
       "--disable-background-networking", "--user-data-dir=" + profile.string(),
       "--virtual-time-budget=10000", "--dump-dom", "file://" + fs::absolute(s.index).string()},
      "chromium");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(
      r.output, m, std::regex("data-images-total=\"(\\d+)\" data-images-loaded=\"(\\d+)\"")))
      << r.output.substr(0, 2000);
  EXPECT_EQ(std::stoi(m[1]), s.pictures);
  EXPECT_EQ(std::stoi(m[2]), s.pictures);
  // A picture removed from the folder is seen as not loaded: the check can fail.
  fs::remove(s.index.parent_path() / "img/surfels.png");
  const ProcessResult broken = RunProcess(
      {"chromium", "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
       "--disable-background-networking", "--user-data-dir=" + profile.string(),
       "--virtual-time-budget=10000", "--dump-dom", "file://" + fs::absolute(s.index).string()},
      "chromium");
  ASSERT_TRUE(std::regex_search(broken.output, m, std::regex("data-images-loaded=\"(\\d+)\"")));
  EXPECT_EQ(std::stoi(m[1]), s.pictures - 1);
  fs::remove_all(profile);
  fs::remove_all(scan);
}

}  // namespace
}  // namespace srf::bench
