// One capture of the small rig (configs/rigs/sim-small.yaml) through the real GigE Vision path:
// its six cameras are Aravis cameras, each served by an in-process Aravis fake GigE Vision camera
// carrying the simulated images (sim/gv_fake_camera.h) on its own address of a private loopback
// (private_loopback.h); table, arm and lamps are the simulated devices. Every HDR image is
// compared with the same capture through the simulated cameras.

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>

#include "capture_fixture.h"
#include "core/image.h"
#include "hw/aravis_camera.h"
#include "private_loopback.h"
#include "sim/gv_fake_camera.h"

namespace srf::acquire {
namespace {

using testing::SimBench;
using testing::TempDir;
using testing::WriteText;

// Table steps of the capture: the small rig's 12 cut to two (one table turn), which keeps the test
// under about two minutes on two shared cores (a step is 26 units of 6 cameras x 4 exposures,
// captured twice); cameras, lamps, arm positions, sensor and scene are the small rig's own.
constexpr int kSteps = 2;

std::string Serial(int camera) { return fmt::format("SRFGIGE{}", camera); }

// The small rig's text with `steps` table steps, and for `gige` each camera on the Aravis back
// end at its fake's serial.
std::string SmallRig(int steps, bool gige) {
  YAML::Node rig =
      YAML::LoadFile((fs::path(SRF_SOURCE_DIR) / "configs/rigs/sim-small.yaml").string());
  rig["turntable"]["steps"] = steps;
  if (gige)
    for (size_t c = 0; c < rig["cameras"].size(); ++c) {
      rig["cameras"][c]["backend"] = "aravis";
      rig["cameras"][c]["address"] = Serial(int(c));
    }
  YAML::Emitter out;
  out << rig;
  return std::string(out.c_str()) + "\n";
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

TEST(GigeCapture, SmallRigThroughSixFakeCamerasMatchesTheSimulatedCameras) {
  // First, before any thread starts: six fakes need six addresses (ARCHITECTURE.md section 6).
  const std::string netns = testing::EnterPrivateLoopback(6);
  ASSERT_EQ(netns, "") << "no private loopback for the six fake cameras";

  TempDir dir;
  WriteText(dir.path / "gige.yaml", SmallRig(kSteps, true));
  WriteText(dir.path / "simcam.yaml", SmallRig(kSteps, false));
  SimBench gige(dir.path / "gige.yaml", /*sim_cameras=*/false);
  const Rig& rig = gige.rig;
  ASSERT_EQ(rig.cameras.size(), 6u);
  ASSERT_EQ(rig.cameras[0].pixel_format, "RGB16");
  ASSERT_EQ(rig.cameras[0].bit_depth, 12);
  ASSERT_EQ(rig.cameras[0].intrinsics.width, 256);

  // Camera c's fake on 127.0.0.(c+1), rendering rig camera c in the bench's world state, which
  // the simulated table, arm and lamps change.
  std::vector<std::unique_ptr<sim::GvFakeCamera>> fakes;
  fakes.reserve(6);
  for (int c = 0; c < 6; ++c)
    fakes.push_back(std::make_unique<sim::GvFakeCamera>(
        gige.world, gige.state, c, fmt::format("127.0.0.{}", c + 1), Serial(c)));
  // Aravis discovery over the one loopback finds every fake at its own address.
  std::set<std::string> found;
  for (const auto& d : hw::ListAravisCameras())
    for (int c = 0; c < 6; ++c)
      if (d.serial == Serial(c)) {
        EXPECT_EQ(d.address, fmt::format("127.0.0.{}", c + 1)) << d.serial;
        EXPECT_EQ(d.protocol, "GigEVision") << d.serial;
        found.insert(d.serial);
      }
  ASSERT_EQ(found.size(), 6u) << "discovered " << found.size() << " of the 6 fake cameras";

  CaptureOptions o;
  o.targets = false;  // the object, its plates and the response: what every scan captures
  auto start = std::chrono::steady_clock::now();
  const CaptureSummary s = Capture(gige.Request(dir.path / "gige", o, false));
  const double gige_s = Seconds(start);
  const int arms = rig.NumArmPositions(), lamps = int(rig.lamps.size());
  ASSERT_EQ(arms, 6);
  ASSERT_EQ(lamps, 4);
  EXPECT_EQ(s.units_written, kSteps * (2 + arms * lamps));  // plate and backlit plate per step
  EXPECT_EQ(s.exposures_taken, s.units_written * 4 * 6);    // the fixed bracket of four
  // Each fake served its camera's exposures (the bracket of each unit, the dark frame and the
  // response bracket) and one more frame per retry: the fake never resends a lost packet, so a
  // frame that arrives incomplete is triggered again. Through the packet socket (root) or the
  // 4 MiB socket buffer that is rare: none in most runs here, one frame of 1344 in a run at load
  // 8 with Aravis's debug log on. A stream that loses packets regularly fails this bound.
  const int64_t per_camera = s.exposures_taken / 6 + 1 + int64_t(ResponseExposures(rig).size());
  int64_t served = 0;
  for (int c = 0; c < 6; ++c) {
    EXPECT_GE(fakes[c]->FramesServed(), per_camera) << Serial(c);
    served += fakes[c]->FramesServed();
  }
  EXPECT_EQ(served, 6 * per_camera + s.retries);
  EXPECT_LE(s.retries, 6 * per_camera / 100);

  SimBench simcam(dir.path / "simcam.yaml");
  start = std::chrono::steady_clock::now();
  Capture(simcam.Request(dir.path / "simcam", o, false));
  const double simcam_s = Seconds(start);
  std::printf(
      "capture of %d units x 6 cameras: %.1f s through GigE Vision (%lld frames served, "
      "%lld retried), %.1f s simulated\n",
      int(s.units_written), gige_s, (long long)served, (long long)s.retries, simcam_s);

  // Every merged image of the two captures, pixel by pixel: relative difference where the
  // simulated capture saw light. Both paths give the same digital numbers (one sensor model, the
  // noise seeded per capture unit, the fake exposing as the client set it), so the images are
  // equal (measured: 0). A camera served by the wrong fake, a frame of another exposure or unit,
  // or an exposure the fake did not use, moves whole images by percents (docs/ARCHITECTURE.md 5a).
  int images = 0;
  double worst_median = 0, worst_max = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir.path / "simcam")) {
    if (e.path().extension() != ".exr") continue;
    const fs::path rel = fs::relative(e.path(), dir.path / "simcam");
    const Image b = ReadExr(e.path()), a = ReadExr(dir.path / "gige" / rel);
    ASSERT_EQ(a.data.size(), b.data.size()) << rel;
    std::vector<double> d;
    for (size_t i = 0; i < a.data.size(); ++i)
      if (b.data[i] > 0) d.push_back(std::abs(a.data[i] - b.data[i]) / b.data[i]);
    ASSERT_GT(d.size(), a.data.size() / 2) << rel;
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    const double median = d[d.size() / 2], max = *std::max_element(d.begin(), d.end());
    EXPECT_LE(median, 1e-6) << rel;
    EXPECT_LE(max, 1e-6) << rel;
    worst_median = std::max(worst_median, median);
    worst_max = std::max(worst_max, max);
    ++images;
  }
  std::printf("%d HDR images compared: worst median relative difference %.3g, worst max %.3g\n",
              images, worst_median, worst_max);
  EXPECT_EQ(images, int(s.units_written) * 6);
}

}  // namespace
}  // namespace srf::acquire
