// One capture through the real GigE Vision path: the rig's cameras are Aravis cameras, served by
// in-process Aravis fake GigE Vision cameras carrying the simulated images (sim/gv_fake_camera.h);
// table, arm and lamps are the simulated devices. The result is compared with the same capture
// through the simulated cameras.

#include <arv.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "capture_fixture.h"
#include "core/error.h"
#include "core/image.h"
#include "sim/gv_fake_camera.h"

namespace srf::acquire {
namespace {

using testing::SimBench;
using testing::TempDir;
using testing::WriteText;

std::string GigeRig(const std::string& backend, int cameras) {
  std::string cams;
  const char* eyes[] = {"[0.9962, 0.0000, 0.1872]", "[0.6820, 0.0000, 0.8314]"};
  for (int i = 0; i < cameras; ++i)
    cams += fmt::format(R"(  - id: cam{0}
    backend: {1}
    address: SRFACQ{0}
    width: 64
    height: 48
    pixel_format: Mono8
    bit_depth: 8
    intrinsics: {{fx: 200, fy: 200, cx: 31.5, cy: 23.5}}
    cam_from_rig: {{eye_m: {2}, look_at: [0, 0, 0.1]}}
    exposure_min_us: 50
    exposure_max_us: 200000
    readout_s: 0.01
)",
                        i, backend, eyes[i]);
  return fmt::format(R"(rig:
  name: gige
  backend: sim
cameras:
{}turntable:
  steps: 2
  speed_deg_s: 60
  accel_deg_s2: 120
lamps:
  - id: lamp0
    line: {{chip: simchip0, offset: 0}}
    elevation_deg: 30
    azimuth_deg: 30
    distance_m: 1.5
  - id: lamp1
    line: {{chip: simchip0, offset: 1}}
    elevation_deg: 60
    azimuth_deg: -30
    distance_m: 1.5
sim:
  scene: doll
  seed: 3
  samples_per_pixel: 1
)",
                     cams);
}

bool Discovered(const std::string& serial) {
  arv_update_device_list();
  for (unsigned i = 0; i < arv_get_n_devices(); ++i)
    if (const char* s = arv_get_device_serial_nbr(i); s && serial == s) return true;
  return false;
}

TEST(GigeCapture, CaptureThroughAravisFakeCamerasMatchesTheSimulatedCameras) {
  TempDir dir;
  // One fake per address (DESIGN.md 5.1): the second camera on 127.0.0.2, when loopback
  // discovery reaches it; otherwise the capture runs with one camera.
  WriteText(dir.path / "gige.yaml", GigeRig("aravis", 2));
  const Rig rig2 = LoadRig((dir.path / "gige.yaml").string());
  auto world = std::shared_ptr<sim::SimWorld>(sim::SimWorld::FromRig(rig2));
  auto state = std::make_shared<sim::WorldState>(int(rig2.lamps.size()));
  std::vector<std::unique_ptr<sim::GvFakeCamera>> fakes;
  fakes.push_back(std::make_unique<sim::GvFakeCamera>(world, state, 0, "127.0.0.1", "SRFACQ0"));
  int cameras = 1;
  try {
    fakes.push_back(std::make_unique<sim::GvFakeCamera>(world, state, 1, "127.0.0.2", "SRFACQ1"));
    if (Discovered("SRFACQ1")) cameras = 2;
  } catch (const DeviceError& e) {
    std::printf("second fake camera not started: %s\n", e.what());
  }
  ASSERT_TRUE(Discovered("SRFACQ0"));
  std::printf("GigE Vision capture with %d fake camera(s)\n", cameras);
  if (cameras == 1) {
    fakes.resize(1);
    WriteText(dir.path / "gige.yaml", GigeRig("aravis", 1));
  }
  // Table and lamps are simulated devices on the world state the fakes render.
  SimBench run(dir.path / "gige.yaml", /*sim_cameras=*/false);
  run.state = state;
  run.registry = hw::RealBackends();
  sim::RegisterSimDevices(&run.registry, run.rig, state, run.clock);
  run.op = std::make_unique<sim::SimOperator>(state);
  CaptureOptions o;
  o.targets = false;
  o.exposures_us = "1000,4000,16000";
  const CaptureSummary s = Capture(run.Request(dir.path / "gige", o, false));
  EXPECT_EQ(s.units_written, 2 + 2 * 2);  // backgrounds, then 2 steps x 2 lamps
  EXPECT_GT(fakes[0]->FramesServed(), 0);

  // The same rig with simulated cameras.
  WriteText(dir.path / "simcam.yaml", GigeRig("sim", cameras));
  SimBench simcam(dir.path / "simcam.yaml");
  Capture(simcam.Request(dir.path / "simcam", o, false));
  for (int c = 0; c < cameras; ++c)
    for (int step = 0; step < 2; ++step)
      for (int lamp = 0; lamp < 2; ++lamp) {
        const std::string f = fmt::format("hdr/cam{}/s{:03}_a00_l{:02}.exr", c, step, lamp);
        const Image a = ReadExr(dir.path / "gige" / f), b = ReadExr(dir.path / "simcam" / f);
        ASSERT_EQ(a.data.size(), b.data.size()) << f;
        std::vector<double> rel;
        for (size_t i = 0; i < a.data.size(); ++i)
          if (b.data[i] > 0) rel.push_back(std::abs(a.data[i] - b.data[i]) / b.data[i]);
        ASSERT_GT(rel.size(), 100u) << f;
        std::nth_element(rel.begin(), rel.begin() + rel.size() / 2, rel.end());
        EXPECT_LE(rel[rel.size() / 2], 0.02) << f;
      }
}

}  // namespace
}  // namespace srf::acquire
