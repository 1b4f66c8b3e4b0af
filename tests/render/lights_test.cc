// Lights (render/lights.h) and animation files (render/animation.h).

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/image.h"
#include "render/animation.h"
#include "render/lights.h"

namespace srf::render {
namespace {

TEST(LightsTest, UniformEnvironmentIntegratesToFourPi) {
  Image map(64, 32, 3);
  for (float& x : map.data) x = 0.5f;
  const EnvironmentSamples s = SampleEnvironment(map, {8, 0.0}, "uniform.exr");
  EXPECT_EQ(s.cells, 8 * 16);
  EXPECT_EQ(int(s.to_light.size()), 8 * 16);
  Eigen::Vector3d total = Eigen::Vector3d::Zero();
  for (const auto& c : s.rgb) total += c;
  EXPECT_NEAR(total.x(), 0.5 * 4 * std::numbers::pi, 1e-9);
  for (const auto& d : s.to_light) EXPECT_NEAR(d.norm(), 1.0, 1e-12);
}

TEST(LightsTest, ThresholdDropsDarkCellsAndReportsTheirShare) {
  Image map(64, 32, 3);
  // A bright sun near the top, a faint sky elsewhere.
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 64; ++x)
      for (int c = 0; c < 3; ++c) map.at(x, y, c) = (y < 4 && x < 8) ? 1000.f : 0.001f;
  const EnvironmentSamples s = SampleEnvironment(map, {8, 0.01}, "sun.exr");
  EXPECT_LT(int(s.to_light.size()), 8);
  EXPECT_GE(int(s.to_light.size()), 1);
  EXPECT_GT(s.dropped_fraction, 0);
  EXPECT_LT(s.dropped_fraction, 0.01 * 128);
  for (const auto& d : s.to_light) EXPECT_GT(d.z(), 0.5);  // the sun is up (+z)
}

TEST(LightsTest, BadMapsAreInputErrors) {
  EXPECT_THROW(SampleEnvironment(Image(30, 20, 3), {}, "x.exr"), InputError);
  EXPECT_THROW(SampleEnvironment(Image(8, 4, 3), {12, 0.0}, "x.exr"), InputError);
  Image nan(32, 16, 3);
  nan.data[5] = std::nanf("");
  EXPECT_THROW(SampleEnvironment(nan, {8, 0.0}, "x.exr"), InputError);
}

TEST(LightsTest, AnimatedLightInterpolatesAndHolds) {
  AnimatedLight l;
  LightKey a, b;
  a.time_s = 1;
  a.position_m = {0, 0, 1};
  a.intensity = 1;
  b.time_s = 3;
  b.position_m = {2, 0, 1};
  b.intensity = 3;
  l.keys = {a, b};
  EXPECT_DOUBLE_EQ(l.At(2).position_m.x(), 1.0);
  EXPECT_DOUBLE_EQ(l.At(2).intensity, 2.0);
  EXPECT_DOUBLE_EQ(l.At(0).position_m.x(), 0.0);
  EXPECT_DOUBLE_EQ(l.At(9).position_m.x(), 2.0);
  EXPECT_TRUE(l.StillBetween(3, 5));
  EXPECT_TRUE(l.StillBetween(0, 1));
  EXPECT_FALSE(l.StillBetween(1.5, 2));
  LightRig rig;
  rig.lights.push_back(l);
  l.keys[0].intensity = l.keys[1].intensity = 0;  // contributes nothing: left out
  rig.lights.push_back(l);
  EXPECT_EQ(rig.At(2).size(), 1u);
}

TEST(AnimationTest, ParsesCameraLightsAndWarps) {
  const Animation a = ParseAnimation(R"(
fps: 10
camera:
  width: 128
  height: 96
  fov_deg: 40
  keys:
    - {time_s: 0, eye_m: [1, 0, 0.3], look_at_m: [0, 0, 0.1]}
    - {time_s: 2, eye_m: [0, 1, 0.3]}
lights:
  - type: point
    keys:
      - {time_s: 0, position_m: [1, 1, 1], color: [1, 0, 0]}
      - {time_s: 1, intensity: 2}
  - {type: directional, direction: [0, 0, 2]}
warps:
  - type: sinusoidal
    keys:
      - {time_s: 0, amplitude_m: 0.01, wavelength_m: 0.1}
      - {time_s: 3, phase_deg: 360}
)",
                                     "anim.yaml");
  EXPECT_EQ(a.frames, 31);  // the last key at 3 s, 10 fps
  ASSERT_TRUE(a.lights.has_value());
  ASSERT_EQ(a.lights->lights.size(), 2u);
  const auto now = a.lights->At(0.5);
  ASSERT_EQ(now.size(), 2u);
  EXPECT_NEAR(now[0].rgb.x(), 1.5, 1e-12);
  EXPECT_NEAR(now[1].position_or_direction.z(), 1.0, 1e-12);
  EXPECT_FALSE(a.WarpStillBetween(1, 2));
  EXPECT_TRUE(a.WarpStillBetween(3, 4));
  EXPECT_FALSE(a.CameraStillBetween(0, 1));
  EXPECT_TRUE(a.CameraStillBetween(2, 3));
}

TEST(AnimationTest, TheWaveFileIsAnAnimation) {
  const Animation a = LoadAnimation(std::string(SRF_SOURCE_DIR) + "/configs/anims/wave.yaml");
  EXPECT_EQ(a.warps.size(), 1u);
  EXPECT_FALSE(a.lights.has_value());
  EXPECT_EQ(a.frames, 49);
}

TEST(AnimationTest, EveryShippedAnimationParses) {
  int count = 0;
  for (const auto& e : fs::directory_iterator(std::string(SRF_SOURCE_DIR) + "/configs/anims")) {
    if (e.path().extension() != ".yaml") continue;
    const Animation a = LoadAnimation(e.path().string());
    EXPECT_GE(a.frames, 1) << e.path();
    ++count;
  }
  EXPECT_GE(count, 2);
}

TEST(AnimationTest, ErrorsNameTheKeyAndLine) {
  try {
    ParseAnimation(
        "fps: 24\nlights:\n  - {type: point, position_m: [0, 0, 1], colour: [1, 1, 1]}\n",
        "bad.yaml");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("colour"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad.yaml"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ParseAnimation("lights:\n  - {type: spot}\n", "bad.yaml"), InputError);
  EXPECT_THROW(
      ParseAnimation("camera: {keys: [{time_s: 0, eye_m: [0, 0, 1], look_at_m: [0, 0, 0]}]}\n",
                     "bad.yaml"),
      InputError);  // looking along up
  EXPECT_THROW(ParseAnimation("fps: -1\n", "bad.yaml"), InputError);
}

}  // namespace
}  // namespace srf::render
