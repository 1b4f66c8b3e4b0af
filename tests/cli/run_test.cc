// `srf run` as a user runs it, on a three-camera copy of the small simulated rig: killed during
// acquisition and run again, it resumes the capture; run once more, it skips every stage; with
// one build option changed, it runs build and render only.

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <regex>
#include <string>
#include <thread>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "core/fs.h"
#include "scan/layout.h"
#include "tests/cli/run_srf.h"

namespace srf {
namespace {

using Result = testing::SrfResult;
using testing::Srf;

int64_t Lines(const fs::path& p) {
  std::ifstream in(p);
  int64_t n = 0;
  std::string line;
  while (std::getline(in, line)) ++n;
  return n;
}

// The status column of a stage in the summary table.
std::string Status(const std::string& out, const std::string& stage) {
  std::smatch m;
  if (std::regex_search(out, m, std::regex("\n" + stage + " +([a-z]+)"))) return m[1];
  return "(no row)";
}

TEST(Run, ResumesSkipsAndRerunsWhatChanged) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_run_test_{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  YAML::Node root = YAML::LoadFile(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml");
  YAML::Node cams;
  for (int c : {0, 2, 4}) cams.push_back(root["cameras"][c]);
  root["cameras"] = cams;
  root["lamp_arm"]["positions"] = 1;
  const fs::path rig = dir / "tiny.yaml", anim = dir / "tiny_anim.yaml", scan = dir / "scan";
  WriteFileAtomic(rig, YAML::Dump(root));
  WriteFileAtomic(anim, R"(fps: 4
frames: 3
camera:
  width: 96
  height: 96
  fov_deg: 16
  keys:
    - {time_s: 0, eye_m: [1.0, 0.25, 0.4], look_at_m: [0, 0, 0.11], up: [0, 0, 1]}
lights:
  - {type: point, position_m: [1.2, 0.0, 0.9], color: [1.0, 0.3, 0.2]}
warps:
  - type: twist
    keys:
      - {time_s: 0, center_m: [0, 0, 0], axis: [0, 0, 1], angle_deg_per_m: 0}
      - {time_s: 0.5, angle_deg_per_m: 100}
)");
  const std::string args = fmt::format("run --rig {} --out {} --anim {} --sim-speed 100",
                                       rig.string(), scan.string(), anim.string());

  // Killed (SIGKILL: no chance to clean up) once the capture has journalled some units.
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string bin = fmt::format("{}/cli/srf", SRF_BINARY_DIR);
    std::freopen("/dev/null", "w", stdout);
    std::freopen("/dev/null", "w", stderr);
    ::execl(bin.c_str(), bin.c_str(), "-q", "run", "--rig", rig.c_str(), "--out", scan.c_str(),
            "--anim", anim.c_str(), "--sim-speed", "100", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  const auto t0 = std::chrono::steady_clock::now();
  while (Lines(scan / layout::kJournal) < 20 &&
         std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120))
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "srf run finished before it could be killed";
  const int64_t journalled = Lines(scan / layout::kJournal);
  ASSERT_GE(journalled, 20);

  const Result first = Srf(args);
  ASSERT_EQ(first.code, 0) << first.out;
  EXPECT_EQ(Status(first.out, "acquire"), "resumed") << first.out;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(first.out, m, std::regex("(\\d+) units \\((\\d+) resumed\\)")))
      << first.out;
  EXPECT_GT(std::stoi(m[2]), 10);  // units already in the journal were not captured again
  EXPECT_LT(std::stoi(m[2]), std::stoi(m[1]));
  for (const char* s : {"calibrate", "build", "render"}) EXPECT_EQ(Status(first.out, s), "ran");
  EXPECT_TRUE(fs::exists(scan / layout::RenderVideo("tiny_anim")));
  EXPECT_TRUE(fs::exists(scan / layout::RenderSheet("tiny_anim")));
  EXPECT_TRUE(fs::exists(scan / layout::kReportPage));
  EXPECT_NE(first.out.find("video:"), std::string::npos) << first.out;

  const Result second = Srf(args);
  ASSERT_EQ(second.code, 0) << second.out;
  for (const char* s : {"acquire", "calibrate", "build", "render"})
    EXPECT_EQ(Status(second.out, s), "skipped") << second.out;

  const Result third = Srf(args + " --set build.pca_error=0.02");
  ASSERT_EQ(third.code, 0) << third.out;
  EXPECT_EQ(Status(third.out, "acquire"), "skipped") << third.out;
  EXPECT_EQ(Status(third.out, "calibrate"), "skipped") << third.out;
  EXPECT_EQ(Status(third.out, "build"), "ran") << third.out;
  EXPECT_EQ(Status(third.out, "render"), "ran") << third.out;

  // A misspelt option is one clear error, and nothing runs.
  const Result bad = Srf(args + " --set build.pca_eror=0.02");
  EXPECT_EQ(bad.code, 2) << bad.out;
  EXPECT_NE(bad.out.find("pca_eror"), std::string::npos) << bad.out;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace srf
