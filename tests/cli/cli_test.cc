// Runs the srf program as a user would and checks its output and exit codes.

#include <sys/wait.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "core/fs.h"
#include "core/image.h"
#include "scan/layout.h"
#include "tests/cli/run_srf.h"

namespace srf {
namespace {

using Result = testing::SrfResult;
using testing::Srf;

TEST(Cli, HelpListsWorkingCommandsOnly) {
  const Result r = Srf("--help");
  EXPECT_EQ(r.code, 0);
  for (const char* c : {"rig", "scan", "image", "sim", "--threads", "--quiet"})
    EXPECT_NE(r.out.find(c), std::string::npos) << c << "\n" << r.out;
  EXPECT_EQ(r.out.find("not implemented"), std::string::npos);
}

TEST(Cli, VersionNamesGitRevision) {
  const Result r = Srf("--version");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("srf 0."), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("(git "), std::string::npos) << r.out;
}

TEST(Cli, BadUsageExitsTwo) {
  EXPECT_EQ(Srf("--no-such-flag").code, 2);
  EXPECT_EQ(Srf("frobnicate").code, 2);
  EXPECT_EQ(Srf("rig show").code, 2);  // --rig is required
}

TEST(Cli, RigShowAndBadRigNamesTheKey) {
  const Result ok =
      Srf(fmt::format("rig show --rig {}/configs/rigs/sim-small.yaml", SRF_SOURCE_DIR));
  EXPECT_EQ(ok.code, 0) << ok.out;
  EXPECT_NE(ok.out.find("72 views"), std::string::npos) << ok.out;

  const fs::path bad = fs::temp_directory_path() / fmt::format("srf_cli_bad_{}.yaml", ::getpid());
  std::string text = ReadFile(fs::path(SRF_SOURCE_DIR) / "configs/rigs/sim-small.yaml");
  text.replace(text.find("steps: 12"), 9, "steps: -12");
  WriteFileAtomic(bad, text);
  const Result r = Srf("rig show --rig " + bad.string());
  fs::remove(bad);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("turntable.steps"), std::string::npos) << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << "one clear line:\n" << r.out;
}

TEST(Cli, ScanInfoOnMissingScanExitsTwo) {
  const Result r = Srf("scan info /nonexistent/scan");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("scan.json"), std::string::npos) << r.out;
}

TEST(Cli, HwListShowsEveryBackEnd) {
  const Result r = Srf("hw list");
  EXPECT_EQ(r.code, 0) << r.out;
  for (const char* b : {"aravis cameras:", "tic controllers (libusb):", "gpio chips (libgpiod):"})
    EXPECT_NE(r.out.find(b), std::string::npos) << b << "\n" << r.out;
}

TEST(Cli, HwCheckOnTheSimRigPrintsItsTable) {
  const Result r = Srf(
      fmt::format("hw check --move-deg 0.5 --rig {}/configs/rigs/sim-small.yaml", SRF_SOURCE_DIR));
  EXPECT_EQ(r.code, 0) << r.out;
  // Every axis, lamp and camera row passes (the cameras through the simulator's registered
  // back end); each row is one line "device check pass|FAIL detail".
  for (const char* dev : {"turntable", "lamp_arm", "lamp0", "lamp3", "backlight", "cam0", "cam5"}) {
    const size_t at = r.out.find(fmt::format("  {} ", dev));
    ASSERT_NE(at, std::string::npos) << dev << "\n" << r.out;
    const std::string line = r.out.substr(at, r.out.find('\n', at) - at);
    EXPECT_NE(line.find(" pass "), std::string::npos) << line;
  }
  EXPECT_EQ(r.out.find("FAIL"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(" checks: "), std::string::npos) << r.out;
}

}  // namespace
}  // namespace srf

namespace srf {
namespace {

TEST(Cli, CalibrateIntrinsicsOnDebianImagesWritesCameraJson) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_cli_intr_{}", ::getpid());
  fs::create_directories(dir / "images");
  for (int i = 1; i <= 14; ++i) {
    const fs::path p = fmt::format("/usr/share/doc/opencv-doc/examples/data/left{:02}.jpg", i);
    if (fs::exists(p)) fs::copy_file(p, dir / "images" / p.filename());
  }
  const fs::path out = dir / "camera.json";
  const Result r =
      Srf(fmt::format("-q calibrate intrinsics --images {} --pattern chessboard:9x6:0.025 --out {}",
                      (dir / "images").string(), out.string()));
  EXPECT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(ReadFile(out));
  for (const char* k : {"fx", "fy", "cx", "cy", "distortion", "rms"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_NEAR(j["fx"].get<double>(), 534, 5);
  EXPECT_LT(j["rms"].get<double>(), 0.5);
  // Bad pattern: exit 2, nothing written over the existing result.
  const std::string before = ReadFile(out);
  const Result bad =
      Srf(fmt::format("calibrate intrinsics --images {} --pattern chessboard:9x6 --out {}",
                      (dir / "images").string(), out.string()));
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.out.find("--pattern"), std::string::npos) << bad.out;
  EXPECT_EQ(ReadFile(out), before);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace srf

namespace srf {
namespace {

TEST(Cli, BenchWritesResultsWithTargets) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_cli_bench_{}", ::getpid());
  const Result r = Srf(fmt::format("-q bench --suite impostor --repeats 1 --out {}", dir.string()));
  EXPECT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(ReadFile(dir / "results.json"));
  const auto& targets = j["suites"]["impostor"]["targets"];
  ASSERT_FALSE(targets.empty());
  for (const char* k : {"name", "value", "unit", "target", "met"})
    EXPECT_TRUE(targets[0].contains(k)) << k;
  EXPECT_TRUE(fs::exists(dir / "summary.md"));
  EXPECT_EQ(Srf(fmt::format("bench --suite nope --out {}", dir.string())).code, 2);
  fs::remove_all(dir);
}

TEST(Cli, SimRenderWritesLinearTruth) {
  const fs::path out = fs::temp_directory_path() / fmt::format("srf_cli_sim_{}.exr", ::getpid());
  const fs::path alpha = fs::temp_directory_path() / fmt::format("srf_cli_simA_{}.exr", ::getpid());
  const std::string rig = fmt::format("{}/configs/rigs/sim-small.yaml", SRF_SOURCE_DIR);
  const Result r =
      Srf(fmt::format("sim render --rig {} --view cam2:3 --lamp 9 --spp 1 --out {} "
                      "--alpha {}",
                      rig, out.string(), alpha.string()));
  ASSERT_EQ(r.code, 0) << r.out;
  const Image img = ReadExr(out);
  EXPECT_EQ(img.width, 256);
  EXPECT_EQ(img.channels, 3);
  EXPECT_EQ(img.metadata.at("srf.scene"), "doll");
  const Image a = ReadExr(alpha);
  double lit = 0, covered = 0;
  for (size_t p = 0; p < img.pixels(); ++p) {
    lit += img.data[3 * p] > 0.02f;
    covered += a.data[p] > 0.5f;
  }
  EXPECT_GT(lit, 500);
  EXPECT_GT(covered, 2000);
  fs::remove(out);
  fs::remove(alpha);
  // Bad views and lamps are usage errors, leave no file, and name the flag.
  const Result bad = Srf(fmt::format("sim render --rig {} --view 9:0 --out {}", rig, out.string()));
  EXPECT_EQ(bad.code, 2) << bad.out;
  EXPECT_NE(bad.out.find("--view"), std::string::npos) << bad.out;
  EXPECT_EQ(
      Srf(fmt::format("sim render --rig {} --view 0:0 --lamp 99 --out {}", rig, out.string())).code,
      2);
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
}  // namespace srf

namespace srf {
namespace {

// The deformed truth (sim/warped_truth.h): the paper's wave on the doll changes the image, keeps it
// finite, and records the warp in the EXR.
TEST(Cli, SimRenderWithAWarpRendersTheDeformedTruth) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_cli_warp_{}", ::getpid());
  fs::create_directories(dir);
  const std::string rig = fmt::format("{}/configs/rigs/sim-small.yaml", SRF_SOURCE_DIR);
  const std::string anim = fmt::format("{}/configs/anims/wave.yaml", SRF_SOURCE_DIR);
  ASSERT_EQ(Srf(fmt::format("sim render --rig {} --view cam2:3 --lamp 9 --spp 1 --out {}", rig,
                            (dir / "rest.exr").string()))
                .code,
            0);
  const Result r = Srf(fmt::format(
      "sim render --rig {} --view cam2:3 --lamp 9 --spp 1 --warp {} --time 0.5 --out {}", rig, anim,
      (dir / "wave.exr").string()));
  ASSERT_EQ(r.code, 0) << r.out;
  const Image rest = ReadExr(dir / "rest.exr"), wave = ReadExr(dir / "wave.exr");
  ASSERT_EQ(rest.data.size(), wave.data.size());
  double changed = 0;
  for (size_t i = 0; i < wave.data.size(); ++i) {
    ASSERT_TRUE(std::isfinite(wave.data[i]));
    changed += std::abs(wave.data[i] - rest.data[i]) > 1e-3f;
  }
  EXPECT_GT(changed, 500);  // the wave moves the body by up to 11.5 mm, several pixels
  EXPECT_NE(wave.metadata.at("srf.warp").find("wave.yaml"), std::string::npos);
  const Result bad = Srf(fmt::format("sim render --rig {} --view 0:0 --warp {} --out {}", rig, rig,
                                     (dir / "bad.exr").string()));
  EXPECT_EQ(bad.code, 2) << bad.out;
  EXPECT_FALSE(fs::exists(dir / "bad.exr"));
  fs::remove_all(dir);
}

// srf calibrate SCAN: a folder that is not a scan, or a scan without target captures, is bad
// input (exit 2) with a message naming what is missing.
TEST(Cli, CalibrateScanNamesWhatIsMissing) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_cli_calib_{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  const Result none = Srf(fmt::format("calibrate {}", dir.string()));
  EXPECT_EQ(none.code, 2) << none.out;
  EXPECT_NE(none.out.find("scan.json"), std::string::npos) << none.out;
  const fs::path scan = dir / "scan";
  const Result made =
      Srf(fmt::format("-q sim scan --rig {}/configs/rigs/sim-small.yaml --out {} "
                      "--no-hdr --no-backgrounds",
                      SRF_SOURCE_DIR, scan.string()));
  ASSERT_EQ(made.code, 0) << made.out;
  const Result no_targets = Srf(fmt::format("calibrate {}", scan.string()));
  EXPECT_EQ(no_targets.code, 2) << no_targets.out;
  EXPECT_NE(no_targets.out.find("targets/target"), std::string::npos) << no_targets.out;
  const Result bad = Srf(fmt::format("calibrate {} --lamp-model far", dir.string()));
  EXPECT_EQ(bad.code, 2) << bad.out;
  EXPECT_NE(bad.out.find("--lamp-model"), std::string::npos) << bad.out;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace srf

namespace srf {
namespace {

// srf verify on a hostile scan.json: outputs recorded as /etc/hostname and ../../outside.txt (with
// their true digests, so a verify that followed them would call the scan intact) are a malformed
// manifest, exit code 2, naming scan.json, the stage and the entry; nothing outside is read.
TEST(Cli, VerifyRefusesPathsOutsideTheScan) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_cli_hostile_{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir / "scan");
  WriteFileAtomic(dir / "outside.txt", "outside the scan");
  for (const std::string entry : {"/etc/hostname", "../outside.txt"}) {
    const fs::path target = entry[0] == '/' ? fs::path(entry) : dir / "outside.txt";
    if (!fs::is_regular_file(target)) continue;
    const nlohmann::json m = {
        {"format", "srfkit-scan"},
        {"format_version", 1},
        {"stages", {{{"stage", "build-hull"}, {"outputs", {{entry, Sha256File(target)}}}}}}};
    WriteFileAtomic(dir / "scan/scan.json", m.dump(2));
    const Result r = Srf(fmt::format("verify {}", (dir / "scan").string()));
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find(fmt::format("{}: stage \"build-hull\": outputs: \"{}\": malformed "
                                     "manifest: expected a path inside the scan folder",
                                     (dir / "scan/scan.json").string(), entry)),
              std::string::npos)
        << r.out;
    EXPECT_EQ(r.out.find("intact"), std::string::npos) << r.out;
  }
  fs::remove_all(dir);
}

TEST(Cli, BuildWithoutCalibrationAndVerify) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_cli_build_{}", ::getpid());
  fs::remove_all(dir);
  // sim-small cut to 4 table steps.
  std::string rig = ReadFile(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml");
  const size_t at = rig.find("  steps: 12");
  ASSERT_NE(at, std::string::npos);
  rig.replace(at, 11, "  steps: 4");
  const fs::path rig_file =
      fs::temp_directory_path() / fmt::format("srf_cli_rig_{}.yaml", ::getpid());
  WriteFileAtomic(rig_file, rig);
  Result r = Srf(fmt::format("-q sim scan --rig {} --no-hdr --no-backgrounds --out {}",
                             rig_file.string(), dir.string()));
  ASSERT_EQ(r.code, 0) << r.out;
  r = Srf(fmt::format("verify {}", dir.string()));
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("all intact"), std::string::npos) << r.out;
  fs::remove(dir / layout::TruthMask("cam1", 3));
  r = Srf(fmt::format("verify {}", dir.string()));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("truth/masks/cam1/s003.png: missing"), std::string::npos) << r.out;
  fs::remove(dir / layout::kCalibratedRig);
  r = Srf(fmt::format("build {}", dir.string()));
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("srf calibrate"), std::string::npos) << r.out;
  EXPECT_EQ(Srf(fmt::format("build {} --depth 40", dir.string())).code, 2);
  fs::remove_all(dir);
  fs::remove(rig_file);
}

}  // namespace
}  // namespace srf
