// The Aravis back end against Aravis's fake GigE Vision camera, started in this process on
// 127.0.0.1 (arv_gv_fake_camera_new) and stopped by each test: the real GVCP/GVSP path over
// loopback.

#include "hw/aravis_camera.h"

#include <arv.h>

#include <chrono>
#include <cmath>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "core/error.h"

namespace srf::hw {
namespace {

class FakeGvCamera {
 public:
  explicit FakeGvCamera(const std::string& serial) : serial_(serial) {
    fake_ = arv_gv_fake_camera_new("127.0.0.1", serial.c_str());
  }
  ~FakeGvCamera() { Stop(); }
  bool running() const { return fake_ && arv_gv_fake_camera_is_running(fake_); }
  void Stop() { g_clear_object(&fake_); }
  const std::string& serial() const { return serial_; }

 private:
  std::string serial_;
  ArvGvFakeCamera* fake_ = nullptr;
};

CameraConfig Config(const std::string& id, const std::string& address) {
  CameraConfig c;
  c.id = id;
  c.backend = "aravis";
  c.address = address;
  c.exposure_min_us = 10;
  c.exposure_max_us = 1e6;
  return c;
}

// The fake's Mono8 generator (Aravis src/arvfakecamera.c, arv_fake_camera_diagonal_ramp):
// ((x + y + frame_id) mod 255) * scale, scale = 1 + gain + log10(exposure_us / 10000),
// clamped to 0..255 and truncated to an integer.
uint8_t Expected(int x, int y, uint64_t frame_id, double exposure_us, double gain) {
  const double scale = 1.0 + gain + std::log10(exposure_us / 10000.0);
  const double v = double((x + y + frame_id) % 255) * scale;
  return v < 0 ? 0 : v > 255 ? 255 : uint8_t(v);
}

int Mismatches(const cv::Mat& img, uint64_t frame_id, double exposure_us, double gain) {
  int bad = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x)
      bad += img.at<uint8_t>(y, x) != Expected(x, y, frame_id, exposure_us, gain);
  return bad;
}

TEST(AravisCamera, DiscoversTheFakeOnLoopback) {
  FakeGvCamera fake("SRFDISC1");
  ASSERT_TRUE(fake.running());
  bool found = false;
  for (const auto& d : ListAravisCameras())
    if (d.serial == fake.serial()) {
      found = true;
      EXPECT_EQ(d.vendor, "Aravis");
      EXPECT_EQ(d.protocol, "GigEVision");
    }
  EXPECT_TRUE(found);
}

TEST(AravisCamera, SetsAndReadsBackExposureAndGain) {
  FakeGvCamera fake("SRFSET01");
  auto cam = OpenAravisCamera(Config("cam0", fake.serial()));
  EXPECT_EQ(cam->Info().serial, fake.serial());
  EXPECT_EQ(cam->Info().backend, "aravis");
  cam->SetExposureUs(20000);
  cam->SetGain(3);
  EXPECT_DOUBLE_EQ(cam->ExposureUs(), 20000);
  EXPECT_DOUBLE_EQ(cam->Gain(), 3);
  const CameraSettings s = cam->Settings();
  EXPECT_EQ(s.pixel_format, "Mono8");
  EXPECT_EQ(s.region.width, 512);
  EXPECT_EQ(s.region.height, 512);
}

TEST(AravisCamera, SoftwareTriggeredFrameMatchesTheFakePattern) {
  FakeGvCamera fake("SRFPAT01");
  auto cam = OpenAravisCamera(Config("cam0", fake.serial()));
  cam->SetRegion({0, 0, 320, 240});
  cam->SetTriggerMode(TriggerMode::kSoftware);
  cam->StartAcquisition();
  // Two settings: scale 1 (10000 us, gain 0) and scale 1 + 2 + log10(2) = 3.301 (clips).
  for (auto [exposure, gain] : {std::pair{10000.0, 0.0}, std::pair{20000.0, 2.0}}) {
    cam->SetExposureUs(exposure);
    cam->SetGain(gain);
    cam->Trigger();
    const Frame f = cam->Grab(2.0);
    ASSERT_EQ(f.image.type(), CV_8UC1);
    ASSERT_EQ(f.image.cols, 320);
    ASSERT_EQ(f.image.rows, 240);
    EXPECT_EQ(Mismatches(f.image, f.frame_id, exposure, gain), 0)
        << "frame " << f.frame_id << " at " << exposure << " us, gain " << gain;
    EXPECT_DOUBLE_EQ(f.settings.exposure_us, exposure);
    EXPECT_DOUBLE_EQ(f.settings.gain, gain);
    EXPECT_EQ(f.settings.trigger, TriggerMode::kSoftware);
    EXPECT_GT(f.timestamp_s, 0);
  }
}

TEST(AravisCamera, NoFrameWithoutATrigger) {
  FakeGvCamera fake("SRFTRG01");
  auto cam = OpenAravisCamera(Config("cam0", fake.serial()));
  cam->SetRegion({0, 0, 64, 64});
  cam->SetTriggerMode(TriggerMode::kSoftware);
  cam->StartAcquisition();
  EXPECT_THROW(cam->Grab(0.3), TimeoutError);
  cam->Trigger();
  const Frame f = cam->Grab(2.0);
  EXPECT_EQ(f.image.cols, 64);
  EXPECT_THROW(cam->Grab(0.3), TimeoutError);  // one trigger, one frame
}

// Two fake GigE Vision cameras on one address collide (DESIGN.md 5.1), so the second camera is
// Aravis's in-process Fake interface device; it ignores triggers and runs free.
TEST(AravisCamera, SeveralCamerasAtOnce) {
  FakeGvCamera gv("SRFMULA1");
  ASSERT_TRUE(gv.running());
  arv_enable_interface("Fake");
  std::string fake_id;
  for (const auto& d : ListAravisCameras())
    if (d.protocol == "Fake") fake_id = d.id;
  ASSERT_FALSE(fake_id.empty());
  auto cam_a = OpenAravisCamera(Config("cam0", gv.serial()));
  auto cam_b = OpenAravisCamera(Config("cam1", fake_id));
  EXPECT_EQ(cam_a->Info().serial, gv.serial());
  EXPECT_NE(cam_b->Info().serial, gv.serial());
  cam_a->SetExposureUs(10000);
  cam_b->SetExposureUs(40000);
  for (auto* cam : {cam_a.get(), cam_b.get()}) {
    cam->SetRegion({0, 0, 128, 96});
    cam->SetGain(0);
  }
  cam_a->SetTriggerMode(TriggerMode::kSoftware);
  cam_b->SetTriggerMode(TriggerMode::kFreeRun);
  cam_a->StartAcquisition();
  cam_b->StartAcquisition();
  for (int i = 0; i < 3; ++i) {
    cam_a->Trigger();
    const Frame fa = cam_a->Grab(2.0), fb = cam_b->Grab(2.0);
    EXPECT_EQ(Mismatches(fa.image, fa.frame_id, 10000, 0), 0);
    EXPECT_EQ(Mismatches(fb.image, fb.frame_id, 40000, 0), 0);
  }
  arv_disable_interface("Fake");
}

TEST(AravisCamera, CameraThatDisappearsGivesAClearError) {
  auto fake = std::make_unique<FakeGvCamera>("SRFGONE1");
  auto cam = OpenAravisCamera(Config("cam7", fake->serial()));
  cam->SetRegion({0, 0, 64, 64});
  cam->SetTriggerMode(TriggerMode::kSoftware);
  cam->StartAcquisition();
  cam->Trigger();
  cam->Grab(2.0);
  fake.reset();  // the camera goes away mid-capture
  try {
    cam->Grab(0.3);
    FAIL() << "a grab from a vanished camera returned a frame";
  } catch (const TimeoutError& e) {
    FAIL() << "reported as a plain timeout: " << e.what();
  } catch (const DeviceError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("cam7"), std::string::npos) << msg;
    EXPECT_NE(msg.find("stopped answering"), std::string::npos) << msg;
  }
  // Power the camera back on before closing: closing a vanished camera waits out GVCP's retries
  // on every register it writes (about 10 s), which this test need not measure.
  fake = std::make_unique<FakeGvCamera>("SRFGONE1");
  cam.reset();
}

// A socket buffer far smaller than a 4 MiB frame makes the kernel drop packets, and the fake never
// resends: every frame arrives incomplete, is re-triggered max_incomplete_retries times, and the
// grab fails saying so.
TEST(AravisCamera, IncompleteFramesAreRetriedThenReported) {
  FakeGvCamera fake("SRFLOSS1");
  AravisOptions o;
  o.socket_buffer_bytes = 16 << 10;
  o.packet_socket = false;
  o.max_incomplete_retries = 2;
  auto cam = OpenAravisCamera(Config("cam5", fake.serial()), o);
  cam->SetRegion({0, 0, 2048, 2048});
  cam->SetTriggerMode(TriggerMode::kSoftware);
  cam->StartAcquisition();
  cam->Trigger();
  try {
    cam->Grab(5.0);
    FAIL() << "a complete 4 MiB frame through a 16 KiB socket buffer";
  } catch (const TimeoutError& e) {
    FAIL() << e.what();
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("3 incomplete frames in a row"), std::string::npos)
        << e.what();
  }
}

TEST(AravisCamera, MissingCameraNamesWhatWasLookedFor) {
  try {
    OpenAravisCamera(Config("cam3", "NO-SUCH-SERIAL"));
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("cam3"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("NO-SUCH-SERIAL"), std::string::npos);
  }
}

// Debayering: a Bayer mosaic of a uniform colour comes back as that colour in BGR, for each of
// the four GenICam tile orders.
TEST(AravisConvert, BayerFormatsDebayerToTheSceneColour) {
  const int w = 16, h = 12;
  const uint8_t r = 200, g = 100, b = 30;
  struct Case {
    uint32_t pfnc;
    const char* tile;  // top-left 2x2 tile, row-major
  };
  for (const Case c :
       {Case{ARV_PIXEL_FORMAT_BAYER_RG_8, "RGGB"}, Case{ARV_PIXEL_FORMAT_BAYER_GB_8, "GBRG"},
        Case{ARV_PIXEL_FORMAT_BAYER_GR_8, "GRBG"}, Case{ARV_PIXEL_FORMAT_BAYER_BG_8, "BGGR"}}) {
    std::vector<uint8_t> raw(w * h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const char ch = c.tile[(y % 2) * 2 + (x % 2)];
        raw[y * w + x] = ch == 'R' ? r : ch == 'G' ? g : b;
      }
    const cv::Mat bgr = ConvertAravisImage(raw.data(), raw.size(), w, h, c.pfnc, "test");
    ASSERT_EQ(bgr.type(), CV_8UC3);
    const cv::Vec3b px = bgr.at<cv::Vec3b>(h / 2, w / 2);
    EXPECT_EQ(px[0], b) << c.tile;
    EXPECT_EQ(px[1], g) << c.tile;
    EXPECT_EQ(px[2], r) << c.tile;
  }
}

TEST(AravisConvert, RgbRgb16Mono16AndShortBuffers) {
  const uint8_t rgb[6] = {10, 20, 30, 40, 50, 60};
  const cv::Mat m = ConvertAravisImage(rgb, 6, 2, 1, ARV_PIXEL_FORMAT_RGB_8_PACKED, "t");
  EXPECT_EQ(m.at<cv::Vec3b>(0, 1), cv::Vec3b(60, 50, 40));
  const uint16_t mono16[2] = {1000, 4095};
  const cv::Mat m16 = ConvertAravisImage(mono16, 4, 2, 1, ARV_PIXEL_FORMAT_MONO_16, "t");
  EXPECT_EQ(m16.at<uint16_t>(0, 1), 4095);
  EXPECT_THROW(ConvertAravisImage(rgb, 5, 2, 1, ARV_PIXEL_FORMAT_RGB_8_PACKED, "t"), DeviceError);
  // RGB16 (sim-small's format, 12 bits used): R, G, B little-endian on the wire, BGR out.
  const uint16_t rgb16[6] = {100, 2000, 4095, 7, 8, 9};
  const cv::Mat m48 = ConvertAravisImage(rgb16, 12, 2, 1, kPfncRgb16, "t");
  ASSERT_EQ(m48.type(), CV_16UC3);
  EXPECT_EQ(m48.at<cv::Vec3w>(0, 0), cv::Vec3w(4095, 2000, 100));
  EXPECT_EQ(m48.at<cv::Vec3w>(0, 1), cv::Vec3w(9, 8, 7));
  EXPECT_THROW(ConvertAravisImage(rgb16, 11, 2, 1, kPfncRgb16, "t"), DeviceError);
  EXPECT_THROW(ConvertAravisImage(rgb, 6, 2, 1, ARV_PIXEL_FORMAT_YUV_422_PACKED, "t"), DeviceError);
}

}  // namespace
}  // namespace srf::hw
