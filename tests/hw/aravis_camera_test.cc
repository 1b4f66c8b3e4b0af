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
  // The fake's register file (Aravis src/arvfakecamera.h, ARV_FAKE_CAMERA_REGISTER_*).
  uint32_t Register(uint32_t address) const {
    guint32 v = 0;
    arv_fake_camera_read_register(arv_gv_fake_camera_get_fake_camera(fake_), address, &v);
    return v;
  }
  void SetRegister(uint32_t address, uint32_t value) {
    arv_fake_camera_write_register(arv_gv_fake_camera_get_fake_camera(fake_), address, value);
  }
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

// Aravis's fake has GainAuto (register 0x114: Off 1, Continuous 2, Once 3, arv-fake-camera.xml)
// and no ExposureAuto. Shipped with GainAuto Continuous, the camera is opened with it Off.
TEST(AravisCamera, AutoModesAreTurnedOffAtOpen) {
  FakeGvCamera fake("SRFAUTO1");
  constexpr uint32_t kGainAuto = 0x114;
  fake.SetRegister(kGainAuto, 2);
  auto cam = OpenAravisCamera(Config("cam0", fake.serial()));
  EXPECT_EQ(fake.Register(kGainAuto), 1u);
  const CameraSettings s = cam->Settings();
  EXPECT_EQ(s.gain_auto, "Off");
  EXPECT_EQ(s.exposure_auto, "");  // the fake has none
  // Read back after writing: GainRaw is an integer (Aravis arv_camera_set_gain passes the double
  // to arv_camera_set_integer, which truncates), the frames report what was applied.
  cam->SetGain(2.6);
  EXPECT_DOUBLE_EQ(cam->Gain(), 2);
}

// The hardware trigger's source and activation come from the rig. Aravis's fake offers
// TriggerSource Line0 and Software and TriggerActivation RisingEdge only (arv-fake-camera.xml,
// registers 0x300 mode, 0x304 source, 0x308 activation), so the old constant Line1 is refused.
TEST(AravisCamera, HardwareTriggerSourceAndActivationFromTheRig) {
  FakeGvCamera fake("SRFTSRC1");
  CameraConfig c = Config("cam0", fake.serial());
  c.trigger_source = "Line0";
  auto cam = OpenAravisCamera(c);
  cam->SetTriggerMode(TriggerMode::kHardware);
  EXPECT_EQ(fake.Register(0x300), 1u);  // TriggerMode On
  EXPECT_EQ(fake.Register(0x304), 0u);  // Line0
  EXPECT_EQ(fake.Register(0x308), 0u);  // RisingEdge
  EXPECT_EQ(cam->Settings().trigger, TriggerMode::kHardware);
  cam.reset();
  c.trigger_source = "Line1";
  EXPECT_THROW(OpenAravisCamera(c)->SetTriggerMode(TriggerMode::kHardware), DeviceError);
  c.trigger_source = "Line0";
  c.trigger_activation = "FallingEdge";
  try {
    OpenAravisCamera(c)->SetTriggerMode(TriggerMode::kHardware);
    FAIL() << "FallingEdge on a camera that has only RisingEdge";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("TriggerActivation"), std::string::npos) << e.what();
  }
}

// A frame that arrived for an earlier trigger and was never grabbed is drained before the next
// trigger; the frame grabbed is the new one (the fake's frame id, one per frame it sends).
TEST(AravisCamera, StaleFramesAreDrainedBeforeTheNextTrigger) {
  FakeGvCamera fake("SRFSTAL1");
  auto cam = OpenAravisCamera(Config("cam0", fake.serial()));
  cam->SetRegion({0, 0, 64, 64});
  cam->SetTriggerMode(TriggerMode::kSoftware);
  cam->StartAcquisition();
  EXPECT_EQ(cam->PrepareTrigger(), 0);
  cam->Trigger();
  const Frame first = cam->Grab(2.0);
  EXPECT_EQ(cam->PrepareTrigger(), 0);
  cam->Trigger();  // its frame is left in the stream
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_EQ(cam->PrepareTrigger(), 1);
  cam->Trigger();
  const Frame f = cam->Grab(2.0);
  EXPECT_EQ(f.frame_id, first.frame_id + 2);
  EXPECT_EQ(f.late, 0);
  EXPECT_THROW(cam->Grab(0.3), TimeoutError);
}

// Frame ids tell the latest trigger's frame from a late one, across the 16-bit wrap of GigE
// Vision 1.x block ids (65535 is followed by 1; Aravis's fake starts at 65400 to test that).
TEST(FrameSequence, LateFramesAcrossTheWrapAndResync) {
  FrameSequence s;
  s.Start();
  s.Arm();
  EXPECT_TRUE(s.IsCurrent(65534));
  s.Arm();  // its frame 65535 comes late: the grab times out, the exposure is retaken
  s.Arm();
  EXPECT_FALSE(s.IsCurrent(65535));
  EXPECT_TRUE(s.IsCurrent(1));
  s.Arm();
  EXPECT_TRUE(s.IsCurrent(2));
  s.Arm();
  EXPECT_FALSE(s.IsCurrent(1));  // older still
  EXPECT_TRUE(s.IsCurrent(4));   // newer than expected (a trigger seen twice): accepted
  // A missed trigger: the retake's frame looks late, then nothing comes; Resync mends it.
  s.Arm();  // missed by the camera
  s.Arm();  // the retake: the camera sends 5
  EXPECT_FALSE(s.IsCurrent(5));
  s.Resync();
  s.Arm();
  EXPECT_TRUE(s.IsCurrent(6));
  // 64-bit ids (GigE Vision 2, USB3 Vision) do not wrap.
  FrameSequence w;
  w.Arm();
  EXPECT_TRUE(w.IsCurrent(70000));
  w.Arm();
  w.Arm();
  EXPECT_FALSE(w.IsCurrent(70001));
  EXPECT_TRUE(w.IsCurrent(70002));
}

// The kernel caps a socket's receive buffer at net.core.rmem_max: when that is below one frame
// (or the buffer asked for), the warning says so and how to raise it.
TEST(AravisRmem, WarningSaysHowToRaiseTheLimit) {
  EXPECT_EQ(RmemMaxWarning("camera cam0", 8 << 20, 4 << 20, 3 << 20), "");
  EXPECT_EQ(RmemMaxWarning("camera cam0", -1, 4 << 20, 3 << 20), "");  // unknown: nothing said
  const std::string w = RmemMaxWarning("camera cam0", 212992, 4 << 20, 6000000);
  EXPECT_NE(w.find("camera cam0: net.core.rmem_max is 212992 bytes"), std::string::npos) << w;
  EXPECT_NE(w.find("one frame of 6000000 bytes"), std::string::npos) << w;
  EXPECT_NE(w.find("sudo sysctl -w net.core.rmem_max=6291456"), std::string::npos) << w;
  const std::string b = RmemMaxWarning("camera cam1", 212992, 4 << 20, 1 << 20);
  EXPECT_NE(b.find("sysctl -w net.core.rmem_max=4194304"), std::string::npos) << b;
  EXPECT_GT(ReadRmemMax(), 0);  // this process is in the first network namespace
}

// Two fake GigE Vision cameras on one address collide (ARCHITECTURE.md section 6), so the second
// camera is Aravis's in-process Fake interface device; it ignores triggers and runs free.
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

// Lines followed by padding bytes (SFNC PaddingX; Aravis arv_buffer_get_image_padding) convert
// to the same image as unpadded ones; read without the padding, the image is sheared.
TEST(AravisConvert, PaddedLinesFollowTheStride) {
  const int w = 5, h = 4;
  for (const auto& [pfnc, bpp] :
       {std::pair{uint32_t(ARV_PIXEL_FORMAT_MONO_8), 1}, std::pair{uint32_t(kPfncRgb16), 6},
        std::pair{uint32_t(ARV_PIXEL_FORMAT_BAYER_RG_8), 1}}) {
    const size_t pad = 3, line = size_t(w) * bpp;
    std::vector<uint8_t> tight(line * h), padded((line + pad) * h, 0xEE);
    for (size_t i = 0; i < tight.size(); ++i) tight[i] = uint8_t(7 * i + 1);
    for (int y = 0; y < h; ++y)
      std::copy_n(tight.begin() + y * line, line, padded.begin() + y * (line + pad));
    const cv::Mat want = ConvertAravisImage(tight.data(), tight.size(), w, h, pfnc, "t");
    const cv::Mat got = ConvertAravisImage(padded.data(), padded.size(), w, h, pfnc, "t", pad);
    ASSERT_EQ(got.type(), want.type());
    EXPECT_EQ(cv::norm(got, want, cv::NORM_INF), 0) << pfnc;
    // The last line's padding may be missing; one byte less than that is too short.
    EXPECT_NO_THROW(ConvertAravisImage(padded.data(), padded.size() - pad, w, h, pfnc, "t", pad));
    EXPECT_THROW(ConvertAravisImage(padded.data(), padded.size() - pad - 1, w, h, pfnc, "t", pad),
                 DeviceError);
    // What ignoring the padding gives (as the driver once did): other pixels.
    const cv::Mat sheared = ConvertAravisImage(padded.data(), padded.size(), w, h, pfnc, "t");
    EXPECT_GT(cv::norm(sheared, want, cv::NORM_INF), 0) << pfnc;
  }
}

}  // namespace
}  // namespace srf::hw
