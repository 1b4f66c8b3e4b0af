#include "sim/sim_camera.h"

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "core/yaml_map.h"
#include "sim/virtual_clock.h"

namespace srf::sim {
namespace {

const char kRig[] = R"(rig:
  name: t
  backend: sim
cameras:
  - id: cam0
    width: 48
    height: 40
    pixel_format: RGB16
    bit_depth: 12
    intrinsics: {fx: 120, k1: -0.05}
    cam_from_rig: {eye_m: [0.6, 0, 0.2], look_at: [0, 0, 0.1]}
    readout_s: 0.03
  - id: cam1
    width: 48
    height: 40
    pixel_format: Mono8
    bit_depth: 8
    intrinsics: {fx: 120}
    cam_from_rig: {eye_m: [0.4, 0, 0.5], look_at: [0, 0, 0.1]}
turntable:
  steps: 4
lamp_arm:
  positions: 2
lamps:
  - id: l0
    line: {chip: c, offset: 0}
    elevation_deg: 30
    distance_m: 1.5
sim:
  scene: doll
  seed: 3
  samples_per_pixel: 1
  sensor: {response: {type: linear}}
  faults:
    - {camera: cam0, kind: timeout, frames: [2]}
    - {camera: cam0, kind: corrupt, frames: [4]}
    - {camera: cam0, kind: drop, frames: [5]}
)";

struct Fixture {
  Rig rig;
  std::shared_ptr<SimWorld> world;
  std::shared_ptr<WorldState> state;
  std::shared_ptr<VirtualClock> clock;
  Fixture() {
    rig = ParseRig(YamlMap::LoadString(kRig, "rig.yaml"),
                   (fs::path(SRF_SOURCE_DIR) / "configs/rigs/test.yaml").string());
    world = SimWorld::FromRig(rig);
    state = std::make_shared<WorldState>(1);
    clock = std::make_shared<VirtualClock>(100.0);
  }
};

TEST(SimCamera, TimingExposureAndLamps) {
  Fixture fx;
  SimCamera cam(fx.world, fx.state, 0, fx.clock);
  cam.TurnAutoOff();  // as the driver does at open (hw::DeviceRegistry::OpenCamera)
  cam.SetExposureUs(20000.4);
  EXPECT_EQ(cam.ExposureUs(), 20000);
  EXPECT_THROW(cam.Trigger(), DeviceError);  // not acquiring
  cam.StartAcquisition();
  cam.Trigger();
  const hw::Frame dark = cam.Grab(1.0);
  // Ready after exposure plus readout, on the virtual clock.
  EXPECT_NEAR(fx.clock->Now(), 100.0 + 0.02 + 0.03, 1e-9);
  EXPECT_NEAR(dark.timestamp_s, 100.05, 1e-9);
  EXPECT_EQ(dark.image.type(), CV_16UC3);
  EXPECT_EQ(dark.image.cols, 48);
  fx.state->Update([](WorldSnapshot& s) { s.lamps_on[0] = true; });
  cam.Trigger();
  const hw::Frame lit = cam.Grab(1.0);
  EXPECT_GT(cv::sum(lit.image)[0], 1.5 * cv::sum(dark.image)[0]);
  // A timeout shorter than exposure + readout.
  cam.Trigger();  // exposure 2: the injected timeout
  EXPECT_THROW(cam.Grab(1.0), TimeoutError);
  cam.SetExposureUs(500000);
  cam.Trigger();
  EXPECT_THROW(cam.Grab(0.1), TimeoutError);
  const hw::Frame slow = cam.Grab(1.0);  // the same frame, now ready
  EXPECT_EQ(slow.settings.exposure_us, 500000);
  // Linear response: 25x the exposure gives more signal above black, until saturation.
  const double black = 0.02 * 4095;
  EXPECT_GT(cv::mean(slow.image)[0] - black, 5 * (cv::mean(lit.image)[0] - black));
}

TEST(SimCamera, FaultsAndDeterminism) {
  Fixture fx;
  SimCamera cam(fx.world, fx.state, 0, fx.clock);
  cam.TurnAutoOff();  // as the driver does at open (hw::DeviceRegistry::OpenCamera)
  fx.state->Update([](WorldSnapshot& s) {
    s.lamps_on[0] = true;
    s.table_deg = 90;
  });
  cam.StartAcquisition();
  std::vector<cv::Mat> frames;
  for (int k = 0; k < 6; ++k) {
    cam.Trigger();
    if (k == 2 || k == 5) {
      EXPECT_THROW(cam.Grab(1.0), TimeoutError) << k;  // injected timeout, dropped frame
      continue;
    }
    frames.push_back(cam.Grab(1.0).image);
  }
  // Same unit, same bytes (exposures 0, 1, 3 are the same capture unit).
  EXPECT_EQ(cv::norm(frames[0], frames[1], cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(frames[0], frames[2], cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(frames[0], frames[3], cv::NORM_INF), 100.0);  // exposure 4 is corrupted
  // A second camera object on a fresh world renders the identical frame: reruns are exact.
  Fixture fy;
  SimCamera again(fy.world, fy.state, 0, fy.clock);
  again.TurnAutoOff();  // as the driver does at open (hw::DeviceRegistry::OpenCamera)
  fy.state->Update([](WorldSnapshot& s) {
    s.lamps_on[0] = true;
    s.table_deg = 90;
  });
  again.StartAcquisition();
  again.Trigger();
  EXPECT_EQ(cv::norm(frames[0], again.Grab(1.0).image, cv::NORM_INF), 0.0);
}

TEST(SimCamera, FreeRunHardwareTriggerRegionAndMono) {
  Fixture fx;
  SimCamera cam(fx.world, fx.state, 1, fx.clock);
  cam.TurnAutoOff();  // as the driver does at open (hw::DeviceRegistry::OpenCamera)
  EXPECT_EQ(cam.Info().backend, "sim");
  cam.SetRegion({8, 4, 16, 12});
  EXPECT_THROW(cam.SetRegion({40, 0, 16, 12}), DeviceError);
  cam.SetTriggerMode(hw::TriggerMode::kHardware);
  cam.StartAcquisition();
  EXPECT_THROW(cam.Grab(0.5), TimeoutError);  // no pulse yet
  cam.HardwareTrigger();
  const hw::Frame f = cam.Grab(1.0);
  EXPECT_EQ(f.image.type(), CV_8UC1);
  EXPECT_EQ(f.image.cols, 16);
  EXPECT_EQ(f.image.rows, 12);
  cam.StopAcquisition();
  cam.SetTriggerMode(hw::TriggerMode::kFreeRun);
  cam.StartAcquisition();
  const double t0 = fx.clock->Now();
  cam.Grab(1.0);
  cam.Grab(1.0);
  // Back-to-back frames: each takes exposure (10 ms) + readout (the rig default 50 ms).
  EXPECT_NEAR(fx.clock->Now() - t0, 2 * (0.01 + 0.05), 1e-9);
}

// Cameras as they ship (sim.camera_auto, on by default): ExposureAuto and GainAuto Continuous,
// the camera exposes at its own values whatever is written, and reading them back gives the
// values in use; turned off, the written values apply.
TEST(SimCamera, ShipsWithAutoModesOnUntilTurnedOff) {
  Fixture fx;
  SimCamera cam(fx.world, fx.state, 1, fx.clock);  // cam1: no injected faults
  EXPECT_EQ(cam.Settings().exposure_auto, "Continuous");
  EXPECT_EQ(cam.Settings().gain_auto, "Continuous");
  fx.state->Update([](WorldSnapshot& s) { s.lamps_on[0] = true; });
  cam.SetExposureUs(300);
  cam.SetGain(0);
  cam.StartAcquisition();
  std::vector<double> used;
  for (int k = 0; k < 2; ++k) {
    cam.PrepareTrigger();
    cam.Trigger();
    used.push_back(cam.Grab(1.0).settings.exposure_us);
  }
  EXPECT_EQ(used[0], 10000);    // the camera's own starting value, not the 300 us written
  EXPECT_NE(used[1], used[0]);  // and it moves it after every frame
  EXPECT_EQ(cam.ExposureUs(), cam.Settings().exposure_us);
  EXPECT_NE(cam.ExposureUs(), 300);
  cam.TurnAutoOff();
  EXPECT_EQ(cam.Settings().exposure_auto, "Off");
  EXPECT_EQ(cam.Settings().gain_auto, "Off");
  cam.SetExposureUs(300);
  cam.PrepareTrigger();
  cam.Trigger();
  const hw::Frame f = cam.Grab(1.0);
  EXPECT_EQ(f.settings.exposure_us, 300);
  EXPECT_EQ(f.settings.gain, 0);
}

// A late frame (sim.faults kind late) is held until the next exposure starts; its own Grab times
// out, and after the next trigger it arrives first and is discarded (Frame::late), so the frame
// returned is the one of the latest trigger.
TEST(SimCamera, LateFrameArrivesAfterTheNextTriggerAndIsDiscarded) {
  Fixture fx;
  Rig rig = fx.rig;
  rig.sim["faults"] = YAML::Load("[{camera: cam1, kind: late, frames: [1]}]");
  std::shared_ptr<SimWorld> world = SimWorld::FromRig(rig);
  SimCamera cam(world, fx.state, 1, fx.clock);
  cam.TurnAutoOff();
  cam.StartAcquisition();
  EXPECT_EQ(cam.PrepareTrigger(), 0);
  cam.Trigger();
  EXPECT_EQ(cam.Grab(1.0).frame_id, 0u);
  cam.PrepareTrigger();
  cam.Trigger();  // exposure 1: late
  EXPECT_THROW(cam.Grab(1.0), TimeoutError);
  cam.SetExposureUs(2000);
  EXPECT_EQ(cam.PrepareTrigger(), 0);  // nothing has arrived yet
  cam.Trigger();                       // exposure 2
  const hw::Frame f = cam.Grab(1.0);
  EXPECT_EQ(f.frame_id, 2u);
  EXPECT_EQ(f.late, 1);
  EXPECT_EQ(f.settings.exposure_us, 2000);
  // A frame that arrived before the next trigger is drained by PrepareTrigger.
  cam.Trigger();
  fx.clock->SleepFor(0.5);
  EXPECT_EQ(cam.PrepareTrigger(), 1);
  cam.Trigger();
  EXPECT_EQ(cam.Grab(1.0).frame_id, 4u);
  EXPECT_THROW(cam.Grab(0.2), TimeoutError);
}

// sim.replay_frames (benchmarks of the capture software): a frame is rendered once per kind and
// delivered again whatever the angles; another kind (lamps on, exposure) is rendered anew.
TEST(SimCamera, ReplayFramesRendersEachKindOnceForBenchmarks) {
  Fixture fx;
  Rig rig = fx.rig;
  rig.sim["replay_frames"] = true;
  const std::shared_ptr<SimWorld> replaying = SimWorld::FromRig(rig);
  const auto frames = [&](std::shared_ptr<SimWorld> world) {
    auto state = std::make_shared<WorldState>(1);
    SimCamera cam(world, state, 1, fx.clock);
    cam.TurnAutoOff();
    cam.SetExposureUs(20000);
    cam.StartAcquisition();
    std::vector<cv::Mat> out;
    const auto grab = [&] {
      cam.Trigger();
      out.push_back(cam.Grab(1.0).image);
    };
    state->Update([](WorldSnapshot& s) { s.lamps_on[0] = true; });
    grab();  // 0: lit, table at 0 degrees
    state->Update([](WorldSnapshot& s) { s.table_deg = 90; });
    grab();  // 1: lit, table at 90 degrees
    state->Update([](WorldSnapshot& s) { s.lamps_on[0] = false; });
    grab();  // 2: no lamp
    state->Update([](WorldSnapshot& s) { s.lamps_on[0] = true; });
    cam.SetExposureUs(40000);
    grab();  // 3: lit, another exposure
    return out;
  };
  const auto same = [](const cv::Mat& a, const cv::Mat& b) {
    return cv::norm(a, b, cv::NORM_INF) == 0.0;
  };
  const std::vector<cv::Mat> replayed = frames(replaying), rendered = frames(fx.world);
  EXPECT_TRUE(same(replayed[0], rendered[0]));  // the first of a kind is the rendered frame
  EXPECT_TRUE(same(replayed[1], replayed[0]));  // the table turned: the same frame again
  EXPECT_FALSE(same(rendered[1], rendered[0]));
  EXPECT_FALSE(same(replayed[2], replayed[0]));
  EXPECT_TRUE(same(replayed[2], rendered[2]));
  EXPECT_FALSE(same(replayed[3], replayed[0]));
  EXPECT_TRUE(same(replayed[3], rendered[3]));
}

TEST(SimCamera, OnePerRigCameraOnAVirtualClock) {
  Fixture fx;
  const auto cams = MakeSimCameras(fx.world, fx.state, MakeSimClock(fx.world->config()));
  ASSERT_EQ(cams.size(), 2u);
  EXPECT_EQ(cams[1]->Info().id, "cam1");
  SimConfig realtime = fx.world->config();
  realtime.realtime = true;
  EXPECT_EQ(MakeSimClock(realtime), hw::SystemClock());
}

TEST(SimWorld, TrueRigDiffersFromNominalBySmallErrors) {
  Fixture fx;
  const Rig& n = fx.world->nominal_rig();
  const Rig& t = fx.world->true_rig();
  for (size_t c = 0; c < n.cameras.size(); ++c) {
    const double angle = RotationAngleBetween(n.cameras[c].cam_from_rig.rotation,
                                              t.cameras[c].cam_from_rig.rotation);
    EXPECT_GT(angle, 0);
    EXPECT_LT(angle, 0.3 * 3.14159 / 180);
    EXPECT_NE(n.cameras[c].intrinsics.fx(), t.cameras[c].intrinsics.fx());
    EXPECT_NEAR(n.cameras[c].intrinsics.fx(), t.cameras[c].intrinsics.fx(),
                0.01 * n.cameras[c].intrinsics.fx());
  }
  EXPECT_NE(n.lamps[0].elevation_deg, t.lamps[0].elevation_deg);
  EXPECT_NEAR(n.lamps[0].elevation_deg, t.lamps[0].elevation_deg, 1.5);
  // Same seed, same truth.
  EXPECT_EQ(TrueRig(n, fx.world->config()).cameras[1].intrinsics.params,
            t.cameras[1].intrinsics.params);
}

TEST(SimWorld, RejectsBadSimSections) {
  auto error_of = [](const std::string& sim) {
    std::string y = kRig;
    y = y.substr(0, y.find("sim:\n")) + sim;
    try {
      const Rig r = ParseRig(YamlMap::LoadString(y, "rig.yaml"), "rig.yaml");
      ParseSimConfig(r);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(error_of("sim:\n  sede: 3\n").find("sim.sede: unknown key"), std::string::npos);
  EXPECT_NE(
      error_of("sim:\n  faults: [{camera: camX, kind: drop, frames: [1]}]\n").find("no camera"),
      std::string::npos);
  EXPECT_NE(error_of("sim:\n  faults: [{kind: melt, frames: [1]}]\n").find("expected timeout"),
            std::string::npos);
  EXPECT_NE(error_of("sim:\n  sensor: {response: {type: table, x: [0, 1], y: [0.5, 1]}}\n")
                .find("sim.sensor"),
            std::string::npos);
}

}  // namespace
}  // namespace srf::sim
