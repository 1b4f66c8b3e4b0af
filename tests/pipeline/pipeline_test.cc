// The chain (pipeline/pipeline.h) on a three-camera copy of the small simulated rig: killed
// during acquisition and run again, it resumes the capture; run once more, it skips every stage;
// with one build option changed, it runs build and render only. `srf run` prints the table.

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <regex>
#include <string>
#include <thread>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "pipeline/pipeline.h"
#include "tests/cli/run_srf.h"

namespace srf::pipeline {
namespace {

int64_t Lines(const fs::path& p) {
  std::ifstream in(p);
  int64_t n = 0;
  std::string line;
  while (std::getline(in, line)) ++n;
  return n;
}

// The status column of a stage in `srf run`'s table.
std::string TableStatus(const std::string& out, const std::string& stage) {
  std::smatch m;
  if (std::regex_search(out, m, std::regex("\n" + stage + " +([a-z]+)"))) return m[1];
  return "(no row)";
}

TEST(Pipeline, ResumesSkipsAndRerunsWhatChanged) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_pipeline_test_{}", ::getpid());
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

  // `srf run` killed (SIGKILL: no chance to clean up) once the capture has journalled some units.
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
  while (Lines(scan / "journal.jsonl") < 20 &&
         std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120))
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "srf run finished before it could be killed";
  const int64_t journalled = Lines(scan / "journal.jsonl");
  ASSERT_GE(journalled, 20);

  InitLogging(-1);
  PipelineOptions o;
  o.rig = rig;
  o.animation = anim.string();
  o.devices.sim_speed = 100;
  const PipelineReport first = RunPipeline(scan, o);
  EXPECT_EQ(first.acquire.status, StageStatus::kResumed);
  EXPECT_GT(first.acquire.units_resumed, 10);  // units already in the journal were not captured
  EXPECT_LT(first.acquire.units_resumed, first.acquire.units);
  EXPECT_EQ(first.calibrate.status, StageStatus::kRan);
  EXPECT_EQ(first.build.status, StageStatus::kRan);
  EXPECT_EQ(first.render.status, StageStatus::kRan);
  EXPECT_EQ(first.render.frames, 3);
  EXPECT_TRUE(first.calibrate.truth.has_value());
  EXPECT_TRUE(first.build.hull_truth.has_value());
  EXPECT_EQ(first.render.video, scan / "render/tiny_anim.mp4");
  EXPECT_TRUE(fs::exists(scan / "render/tiny_anim.mp4"));
  EXPECT_TRUE(fs::exists(scan / "render/tiny_anim_contact_sheet.png"));
  EXPECT_TRUE(fs::exists(scan / "report/index.html"));

  const PipelineReport second = RunPipeline(scan, o);
  for (const StageResult* s : second.Stages()) EXPECT_EQ(s->status, StageStatus::kSkipped);

  PipelineOptions changed = o;
  SetStageOptions("", {"build.pca_error=0.02"}, &changed);
  const PipelineReport third = RunPipeline(scan, changed);
  EXPECT_EQ(third.acquire.status, StageStatus::kSkipped);
  EXPECT_EQ(third.calibrate.status, StageStatus::kSkipped);
  EXPECT_EQ(third.build.status, StageStatus::kRan);
  EXPECT_EQ(third.render.status, StageStatus::kRan);

  // A misspelt option is one clear error, before anything runs.
  PipelineOptions bad = o;
  try {
    SetStageOptions("", {"build.pca_eror=0.02"}, &bad);
    FAIL() << "a misspelt option was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.ExitCode(), 2);
    EXPECT_NE(std::string(e.what()).find("pca_eror"), std::string::npos) << e.what();
  }

  // `srf run` prints the report as a table, a row per stage.
  const testing::SrfResult table = testing::Srf(
      fmt::format("run --rig {} --out {} --anim {} --sim-speed 100 --set build.pca_error=0.02",
                  rig.string(), scan.string(), anim.string()));
  ASSERT_EQ(table.code, 0) << table.out;
  EXPECT_NE(table.out.find("stage      status"), std::string::npos) << table.out;
  for (const char* s : {"acquire", "calibrate", "build", "render"})
    EXPECT_EQ(TableStatus(table.out, s), "skipped") << table.out;
  EXPECT_NE(table.out.find("video:"), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("report:"), std::string::npos) << table.out;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace srf::pipeline
