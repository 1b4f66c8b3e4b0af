// The capture on the simulated rig, in this process: a complete scan against the simulator's
// truth and against OpenCV's Debevec, adaptive brackets, camera and stepper faults, a full disk.

#include "acquire/capture.h"

#include <sys/mount.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <set>

#include <gtest/gtest.h>
#include <opencv2/photo.hpp>

#include "acquire/journal.h"
#include "capture_fixture.h"
#include "core/error.h"
#include "core/image.h"
#include "hw/tic.h"
#include "scan/layout.h"
#include "sim/devices/sim_tic.h"

namespace srf::acquire {
namespace {

using testing::Accuracy;
using testing::DataFiles;
using testing::HdrPath;
using testing::JournalContent;
using testing::MeasureAccuracy;
using testing::OpenCvAccuracy;
using testing::SimBench;
using testing::TempDir;
using testing::TinyRigYaml;
using testing::WriteText;

CaptureOptions NoTargets() {
  CaptureOptions o;
  o.targets = false;
  return o;
}

// One uninterrupted capture of the tiny rig (fixed bracket), shared by the tests that compare.
const fs::path& ReferenceScan() {
  static TempDir dir;
  static bool done = false;
  if (!done) {
    WriteText(dir.path / "tiny.yaml", TinyRigYaml());
    SimBench bench(dir.path / "tiny.yaml");
    Capture(bench.Request(dir.path / "scan", NoTargets(), false));
    done = true;
  }
  static const fs::path scan = dir.path / "scan";
  return scan;
}

TEST(Capture, CompleteScanMatchesTheTrueRadianceAndBeatsOpenCv) {
  TempDir dir;
  WriteText(dir.path / "tiny.yaml", TinyRigYaml());
  SimBench bench(dir.path / "tiny.yaml");
  CaptureOptions o = NoTargets();
  o.keep_raw = true;
  const fs::path scan = dir.path / "scan";
  const CaptureSummary s = Capture(bench.Request(scan, o, false));
  EXPECT_FALSE(s.interrupted);
  // 2 background + 2 backlit plates, 2 steps x 2 arm positions x 2 lamps.
  EXPECT_EQ(s.units_total, 12);
  EXPECT_EQ(s.units_written, 12);
  EXPECT_EQ(s.exposures_taken, 12 * 2 * 4);
  for (const char* f :
       {"rig.yaml", "journal.jsonl", "scan.json", "response/cam0.json", "response/cam1.json",
        "background/cam0/s001.exr", "background/cam1/s000_backlit.exr", "hdr/cam1/s001_a01_l01.exr",
        "raw/hdr/cam0/s000_a00_l00_e3.png"})
    EXPECT_TRUE(fs::exists(scan / f)) << f;
  // Same bytes as the reference capture: the result depends on nothing but the rig.
  auto mine = DataFiles(scan), ref = DataFiles(ReferenceScan());
  EXPECT_EQ(mine.size(), ref.size());
  EXPECT_TRUE(mine == ref);

  const Rig rig = LoadRig((scan / layout::kRig).string());
  const Accuracy ours = MeasureAccuracy(scan, [&](int c, const nlohmann::json& line) {
    return ReadExr(scan / layout::Exr(HdrPath(rig, c, line)));
  });
  const Accuracy opencv = OpenCvAccuracy(scan);
  std::printf(
      "median relative error: ours %.4f on %lld well-exposed samples, %.4f on %lld others;"
      " OpenCV %.4f / %.4f\n",
      ours.well, (long long)ours.well_samples, ours.other, (long long)ours.other_samples,
      opencv.well, opencv.other);
  EXPECT_GT(ours.well_samples, 1000);
  EXPECT_LE(ours.well, 0.02);
  EXPECT_LT(ours.well, opencv.well);
}

TEST(Capture, AdaptiveBracketsTakeFewerExposuresAndStayAccurate) {
  TempDir dir;
  WriteText(dir.path / "tiny.yaml", TinyRigYaml());
  SimBench bench(dir.path / "tiny.yaml");
  CaptureOptions o = NoTargets();
  o.bracket = BracketMode::kAdaptive;
  const fs::path scan = dir.path / "scan";
  const CaptureSummary s = Capture(bench.Request(scan, o, false));
  std::printf("adaptive: %lld exposures taken, %lld merged, fixed four: %lld\n",
              (long long)s.exposures_taken, (long long)s.exposures_kept,
              (long long)s.exposures_fixed);
  EXPECT_EQ(s.units_written, 12);
  EXPECT_LT(s.exposures_taken, s.exposures_fixed);
  EXPECT_LE(s.exposures_kept, s.exposures_taken);
  const Rig rig = LoadRig((scan / layout::kRig).string());
  const Accuracy a = MeasureAccuracy(scan, [&](int c, const nlohmann::json& line) {
    return ReadExr(scan / layout::Exr(HdrPath(rig, c, line)));
  });
  std::printf("adaptive: median relative error %.4f (%lld samples), others %.4f (%lld)\n", a.well,
              (long long)a.well_samples, a.other, (long long)a.other_samples);
  EXPECT_LE(a.well, 0.02);
}

// The tiny rig with `sim_extra` (faults) in its sim section, captured into dir/scan.
CaptureSummary CaptureTinyWith(const TempDir& dir, const std::string& sim_extra) {
  WriteText(dir.path / "tiny.yaml", TinyRigYaml(sim_extra));
  SimBench bench(dir.path / "tiny.yaml");
  return Capture(bench.Request(dir.path / "scan", NoTargets(), false));
}

TEST(Capture, CameraTimeoutsAreRetried) {
  TempDir dir;
  const CaptureSummary s =
      CaptureTinyWith(dir,
                      "  faults:\n    - {camera: cam1, kind: timeout, frames: [20, 41]}\n"
                      "    - {camera: cam0, kind: drop, frames: [30]}\n");
  EXPECT_EQ(s.retries, 3);
  EXPECT_EQ(s.units_written, 12);
  // The retried frames are the same frames: the scan equals the fault-free one.
  EXPECT_TRUE(DataFiles(dir.path / "scan") == DataFiles(ReferenceScan()));
}

// Cameras as they ship: the simulated cameras start with ExposureAuto and
// GainAuto Continuous (sim.camera_auto, on by default, as in ReferenceScan), and left on they
// would expose at their own values. The driver turns both off at open, so the scan is the one of
// cameras shipped with them off, to the byte.
TEST(Capture, CamerasShippedWithAutoModesOnGiveTheSameScan) {
  TempDir dir;
  WriteText(dir.path / "tiny.yaml", TinyRigYaml("  camera_auto: false\n"));
  SimBench bench(dir.path / "tiny.yaml");
  ASSERT_FALSE(bench.world->config().camera_auto);
  Capture(bench.Request(dir.path / "scan", NoTargets(), false));
  const auto files = DataFiles(dir.path / "scan");
  EXPECT_GT(files.size(), 12u);
  EXPECT_TRUE(files == DataFiles(ReferenceScan()));
}

// A late frame (sim.faults kind late: it arrives only after the camera's next exposure has
// started) is never taken for the next exposure or lamp: its grab times out, the exposure is
// retaken, the late frame is discarded by its frame id and counted, and the scan equals the
// undisturbed one to the byte.
TEST(Capture, LateFramesAreDiscardedAndTheExposureRetaken) {
  TempDir dir;
  WriteText(dir.path / "tiny.yaml",
            TinyRigYaml("  faults:\n    - {camera: cam0, kind: late, frames: [20, 47]}\n"
                        "    - {camera: cam1, kind: late, frames: [33]}\n"));
  SimBench bench(dir.path / "tiny.yaml");
  const CaptureSummary s = Capture(bench.Request(dir.path / "scan", NoTargets(), false));
  EXPECT_EQ(s.late_frames, 3);
  EXPECT_EQ(s.retries, 3);  // each late frame's grab timed out and was triggered again
  EXPECT_EQ(s.units_written, 12);
  EXPECT_NE(s.Describe().find("late frames discarded: 3"), std::string::npos) << s.Describe();
  EXPECT_TRUE(DataFiles(dir.path / "scan") == DataFiles(ReferenceScan()));
}

TEST(Capture, CameraThatKeepsTimingOutStopsTheCaptureCleanly) {
  TempDir dir;
  WriteText(dir.path / "tiny.yaml",
            TinyRigYaml("  faults:\n    - {camera: cam0, kind: timeout, frames: [30, 31, 32]}\n"));
  SimBench bench(dir.path / "tiny.yaml");
  CaptureOptions o = NoTargets();
  o.camera_retries = 2;
  try {
    Capture(bench.Request(dir.path / "scan", o, false));
    ADD_FAILURE() << "expected a DeviceError";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("resume with: srf acquire --resume"), std::string::npos)
        << e.what();
  }
  for (bool on : bench.state->Snapshot().lamps_on) EXPECT_FALSE(on);
}

// Resuming a finished capture does nothing, so scan.json (the acquire record's time and place
// among the records) stays byte for byte as it was.
TEST(Capture, ResumingAFinishedCaptureChangesNoRecord) {
  TempDir dir;
  WriteText(dir.path / "tiny.yaml", TinyRigYaml());
  const fs::path scan = dir.path / "scan";
  {
    SimBench bench(dir.path / "tiny.yaml");
    Capture(bench.Request(scan, NoTargets(), false));
  }
  const std::string before = ReadFile(scan / layout::kManifest);
  SimBench bench(dir.path / "tiny.yaml");
  const CaptureSummary s = Capture(bench.Request(scan, NoTargets(), true));
  EXPECT_EQ(s.units_written, 0);
  EXPECT_EQ(s.units_resumed, s.units_total);
  EXPECT_EQ(ReadFile(scan / layout::kManifest), before);
}

TEST(Capture, StalledStepperStopsCleanlyAndTheCaptureResumes) {
  TempDir dir;
  WriteText(dir.path / "tiny.yaml",
            TinyRigYaml("  axis_faults:\n    - {axis: turntable, kind: stall, move: 1}\n"));
  const fs::path scan = dir.path / "scan";
  int runs = 0;
  bool complete = false;
  size_t last_lines = 0;
  while (!complete && runs < 12) {
    SimBench bench(dir.path / "tiny.yaml");
    try {
      Capture(bench.Request(scan, NoTargets(), runs > 0));
      complete = true;
    } catch (const DeviceError& e) {
      EXPECT_NE(std::string(e.what()).find("resume with"), std::string::npos) << e.what();
      for (bool on : bench.state->Snapshot().lamps_on) EXPECT_FALSE(on);
      EXPECT_FALSE(bench.state->Snapshot().backlight_on);
      // Every run finishes some units before the stall, and the journal only grows.
      const size_t lines = Journal::Open(scan / layout::kJournal).lines().size();
      EXPECT_GT(lines, last_lines);
      last_lines = lines;
    }
    ++runs;
  }
  EXPECT_TRUE(complete);
  EXPECT_GT(runs, 1);
  EXPECT_TRUE(DataFiles(scan) == DataFiles(ReferenceScan()));
}

// A Tic as shipped is in full step. A rig file that does not ask the driver to set 1/16 stops
// the capture before the first move, with the step mode message, and writes no image.
TEST(Capture, FactoryTicInFullStepStopsTheCaptureBeforeTheFirstMove) {
  TempDir dir;
  std::string rig = TinyRigYaml();
  for (size_t p; (p = rig.find("  set_step_mode: true")) != std::string::npos;)
    rig.erase(p, rig.find('\n', p) - p + 1);
  WriteText(dir.path / "tiny.yaml", rig);
  SimBench bench(dir.path / "tiny.yaml");
  try {
    Capture(bench.Request(dir.path / "scan", NoTargets(), false));
    ADD_FAILURE() << "expected a DeviceError";
  } catch (const DeviceError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("turntable"), std::string::npos) << msg;
    EXPECT_NE(msg.find("step mode is 1 microsteps per full step"), std::string::npos) << msg;
    EXPECT_NE(msg.find("set_step_mode: true"), std::string::npos) << msg;
  }
  EXPECT_EQ(bench.state->Snapshot().table_deg, 0);  // never moved
  EXPECT_FALSE(fs::exists(dir.path / "scan" / layout::kHdr));
}

// One keep-alive transfer of the turntable's Tic lost on the bus in the middle of the capture:
// survived, and the scan is byte-identical to the undisturbed one.
TEST(Capture, OneFailedKeepAliveTransferLeavesTheScanByteIdentical) {
  TempDir dir;
  const CaptureSummary s =
      CaptureTinyWith(dir,
                      "  axis_faults:\n    - {axis: turntable, kind: usb_error, move: 1}\n"
                      "    - {axis: lamp_arm, kind: usb_error, move: 2}\n");
  EXPECT_EQ(s.units_written, 12);
  EXPECT_TRUE(DataFiles(dir.path / "scan") == DataFiles(ReferenceScan()));
  // The journal too, but for its header (the rig file, with its fault list, has another digest).
  auto journal = JournalContent(dir.path / "scan"), reference = JournalContent(ReferenceScan());
  ASSERT_EQ(journal.size(), reference.size());
  EXPECT_TRUE(std::equal(journal.begin() + 1, journal.end(), reference.begin() + 1));
}

// The turntable's Tic unplugged for 1.5 s during a move (its own command timeout stops it), then
// plugged back: the capture energizes it again, repeats the move and finishes the same scan.
TEST(Capture, ReplugOfTheTurntableIsSurvivedWithTheSameScan) {
  TempDir dir;
  const CaptureSummary s = CaptureTinyWith(
      dir, "  axis_faults:\n    - {axis: turntable, kind: replug, move: 1, seconds: 1.5}\n");
  EXPECT_EQ(s.units_written, 12);
  EXPECT_TRUE(DataFiles(dir.path / "scan") == DataFiles(ReferenceScan()));
}

// An axis with home_switch: true is homed (the Tic's "go home") before its first move.
TEST(Capture, AxisWithAHomeSwitchIsHomedBeforeTheFirstMove) {
  TempDir dir;
  std::string rig = TinyRigYaml();
  rig.replace(rig.find("  steps: 2\n"), 11, "  steps: 2\n  home_switch: true\n");
  WriteText(dir.path / "tiny.yaml", rig);
  SimBench bench(dir.path / "tiny.yaml");
  std::vector<std::shared_ptr<sim::SimTic>> tics;
  bench.registry.RegisterAxis("sim", [&](const std::string& id, const AxisConfig& c) {
    sim::SimTicOptions o;
    o.world_axis = id == "turntable" ? sim::WorldAxis::kTable : sim::WorldAxis::kArm;
    o.full_steps_per_degree = c.full_steps_per_rev * c.gear_ratio / 360;
    // The shaft starts 10 deg past the switch, which is the world's 0: 10 deg is 1600 microsteps
    // at 1/16 stepping (160 per degree).
    if (id == "turntable") {
      o.start_deg = 10;
      o.home_switch_steps = -1600;
    }
    auto tic = std::make_shared<sim::SimTic>(bench.clock, o, bench.state);
    tics.push_back(tic);
    return hw::OpenTicAxis(id, c, tic->Connect(), bench.clock);
  });
  CaptureOptions o = NoTargets();
  const CaptureSummary s = Capture(bench.Request(dir.path / "scan", o, false));
  EXPECT_EQ(s.units_written, 12);
  ASSERT_EQ(tics.size(), 2u);
  int home = -1, first_target = -1, arm_home = -1;
  const auto t = tics[0]->Transfers();
  for (size_t i = 0; i < t.size(); ++i) {
    if (t[i].request == 0x97 && home < 0) home = int(i);
    if (t[i].request == 0xE0 && first_target < 0) first_target = int(i);
  }
  for (const auto& x : tics[1]->Transfers())
    if (x.request == 0x97) arm_home = 1;
  EXPECT_GE(home, 0) << "the turntable was not homed";
  EXPECT_LT(home, first_target) << "homed after a move";
  EXPECT_EQ(arm_home, -1) << "the arm has no switch";
  // The scan is the undisturbed one: step 0 is the switch (without homing it would be 10 deg off).
  EXPECT_TRUE(DataFiles(dir.path / "scan") == DataFiles(ReferenceScan()));
}

TEST(Capture, FullDiskStopsCleanlyAndTheCaptureResumes) {
  TempDir dir;
  WriteText(dir.path / "tiny.yaml", TinyRigYaml());
  const fs::path scan = dir.path / "scan";
  {
    SimBench bench(dir.path / "tiny.yaml");
    CaptureRequest r = bench.Request(scan, NoTargets(), false);
    auto calls = std::make_shared<int>(0);
    r.free_bytes = [calls](const fs::path&) -> uint64_t {
      return ++*calls <= 6 ? uint64_t(1) << 40 : uint64_t(1) << 20;
    };
    EXPECT_THROW(
        {
          try {
            Capture(r);
          } catch (const RuntimeError& e) {
            EXPECT_NE(std::string(e.what()).find("almost full"), std::string::npos) << e.what();
            throw;
          }
        },
        RuntimeError);
    // Five units were written; every image there is complete and journaled.
    const auto lines = Journal::Open(scan / layout::kJournal).lines();
    std::set<std::string> journaled;
    int units = 0;
    for (const auto& l : lines)
      if (l.value("type", "") == "unit") {
        ++units;
        for (const auto& f : l["files"]) journaled.insert(f.get<std::string>());
      }
    EXPECT_EQ(units, 5);
    for (const auto& [path, bytes] : DataFiles(scan))
      if (path.rfind("response/", 0) != 0) {
        EXPECT_TRUE(journaled.count(path)) << path;
      }
  }
  SimBench bench(dir.path / "tiny.yaml");
  const CaptureSummary s = Capture(bench.Request(scan, NoTargets(), true));
  EXPECT_EQ(s.units_resumed, 5);
  EXPECT_EQ(s.units_written, 7);
  EXPECT_TRUE(DataFiles(scan) == DataFiles(ReferenceScan()));
  EXPECT_EQ(JournalContent(scan), JournalContent(ReferenceScan()));
}

// A real ENOSPC: the scan on a 640 KiB tmpfs (the responses fit, not every unit) (needs root to
// mount; skipped otherwise), with the free-space probe told there is plenty, so the writes
// themselves run out of space.
TEST(Capture, DiskFullInsideAWriteLeavesOnlyCompleteFilesAndResumes) {
  TempDir dir;
  const fs::path mnt = dir.path / "small";
  fs::create_directories(mnt);
  if (::mount("tmpfs", mnt.c_str(), "tmpfs", 0, "size=640k") != 0)
    GTEST_SKIP() << "cannot mount a tmpfs here: " << std::strerror(errno);
  struct Unmount {
    fs::path p;
    ~Unmount() { ::umount(p.c_str()); }
  } unmount{mnt};
  WriteText(dir.path / "tiny.yaml", TinyRigYaml());
  const fs::path scan = mnt / "scan";
  {
    SimBench bench(dir.path / "tiny.yaml");
    CaptureRequest r = bench.Request(scan, NoTargets(), false);
    r.free_bytes = [](const fs::path&) -> uint64_t { return uint64_t(1) << 40; };
    EXPECT_THROW(Capture(r), RuntimeError);
    for (bool on : bench.state->Snapshot().lamps_on) EXPECT_FALSE(on);
  }
  // Every file under its real name is complete; no temporary is left.
  for (const auto& e : fs::recursive_directory_iterator(scan)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
    if (e.path().extension() == ".exr") EXPECT_NO_THROW(ReadExr(e.path())) << e.path();
  }
  const size_t lines = Journal::Open(scan / layout::kJournal).lines().size();
  EXPECT_LT(lines, 15u);
  // Moved to a disk with room, the capture resumes to the same scan.
  const fs::path big = dir.path / "scan";
  fs::copy(scan, big, fs::copy_options::recursive);
  SimBench bench(dir.path / "tiny.yaml");
  Capture(bench.Request(big, NoTargets(), true));
  EXPECT_TRUE(DataFiles(big) == DataFiles(ReferenceScan()));
  EXPECT_EQ(JournalContent(big), JournalContent(ReferenceScan()));
}

TEST(Capture, TooLittleSpaceIsRefusedBeforeAnythingIsWritten) {
  TempDir dir;
  WriteText(dir.path / "tiny.yaml", TinyRigYaml());
  SimBench bench(dir.path / "tiny.yaml");
  CaptureRequest r = bench.Request(dir.path / "scan", NoTargets(), false);
  r.free_bytes = [](const fs::path&) -> uint64_t { return uint64_t(1) << 20; };
  EXPECT_THROW(Capture(r), RuntimeError);
  EXPECT_FALSE(fs::exists(dir.path / "scan"));
}

}  // namespace
}  // namespace srf::acquire
