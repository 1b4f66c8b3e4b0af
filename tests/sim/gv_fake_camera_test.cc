#include "sim/gv_fake_camera.h"

#include <arv.h>
#include <gtest/gtest.h>

#include "core/yaml_map.h"

namespace srf::sim {
namespace {

TEST(GvFakeCamera, ServesTheSimulatedSceneOverGigEVision) {
  const Rig rig = ParseRig(YamlMap::LoadString(R"(rig:
  name: t
  backend: sim
cameras:
  - id: cam0
    width: 64
    height: 48
    bit_depth: 8
    intrinsics: {fx: 160}
    cam_from_rig: {eye_m: [0.6, 0, 0.2], look_at: [0, 0, 0.1]}
turntable:
  steps: 4
lamps:
  - id: l0
    line: {chip: c, offset: 0}
    elevation_deg: 30
    distance_m: 1.5
sim:
  scene: doll
  samples_per_pixel: 1
  sensor: {read_noise_e: 0, shot_noise: false}
)",
                                               "rig.yaml"),
                           (fs::path(SRF_SOURCE_DIR) / "configs/rigs/t.yaml").string());
  auto world = std::shared_ptr<SimWorld>(SimWorld::FromRig(rig));
  auto state = std::make_shared<WorldState>(1);
  state->Update([](WorldSnapshot& s) { s.lamps_on[0] = true; });
  GvFakeCamera fake(world, state, 0, "127.0.0.1", "SRFSIM0");

  // A plain Aravis client: discover the fake by serial, set it up, grab one frame.
  arv_update_device_list();
  std::string id;
  for (unsigned i = 0; i < arv_get_n_devices(); ++i)
    if (const char* s = arv_get_device_serial_nbr(i); s && std::string(s) == "SRFSIM0")
      id = arv_get_device_id(i);
  ASSERT_FALSE(id.empty()) << "the fake was not discovered on loopback";
  GError* error = nullptr;
  ArvCamera* cam = arv_camera_new(id.c_str(), &error);
  ASSERT_TRUE(cam) << (error ? error->message : "");
  arv_camera_set_region(cam, 0, 0, 64, 48, &error);
  ASSERT_EQ(error, nullptr) << error->message;
  arv_camera_set_pixel_format(cam, ARV_PIXEL_FORMAT_MONO_8, &error);
  ASSERT_EQ(error, nullptr) << error->message;
  arv_camera_set_exposure_time(cam, 8000, &error);
  ASSERT_EQ(error, nullptr) << error->message;
  ArvBuffer* buffer = arv_camera_acquisition(cam, 5000000, &error);
  ASSERT_TRUE(buffer) << (error ? error->message : "");
  ASSERT_EQ(arv_buffer_get_status(buffer), ARV_BUFFER_STATUS_SUCCESS);
  size_t size = 0;
  const auto* data = static_cast<const uint8_t*>(arv_buffer_get_data(buffer, &size));
  ASSERT_EQ(size, 64u * 48u);

  // What the simulator says the sensor delivers (noise off, so the comparison is exact).
  PixelFormatInfo mono8;
  ParsePixelFormat("Mono8", &mono8);
  const Sensor sensor(world->config().sensor, 8);
  const cv::Mat want = sensor.Expose(world->Render(0, state->Snapshot()), 8000e-6, 0, mono8, 1);
  int differ = 0, object = 0;
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      differ += data[y * 64 + x] != want.at<uint8_t>(y, x);
      object += want.at<uint8_t>(y, x) > 20;
    }
  EXPECT_EQ(differ, 0);
  EXPECT_GT(object, 100);  // the doll is in the frame, not a test pattern
  EXPECT_GE(fake.FramesServed(), 1);
  g_object_unref(buffer);
  g_object_unref(cam);
}

}  // namespace
}  // namespace srf::sim
