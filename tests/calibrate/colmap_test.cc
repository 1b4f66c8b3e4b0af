#include "calibrate/colmap.h"

#include <unistd.h>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/error.h"
#include "core/process.h"

namespace srf::calibrate {
namespace {

class ColmapTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / fmt::format("srf_colmap_test_{}", ::getpid());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    rig_ = LoadRig(fs::path(SRF_SOURCE_DIR) / "configs/rigs/sim-small.yaml");
    std::vector<CameraIntrinsics> cams;
    for (auto& c : rig_.cameras) cams.push_back(c.intrinsics);
    cams[1].params[8] = 0.003;  // one FULL_OPENCV camera
    model_ = MakeColmapModel(
        cams, rig_.turntable.steps,
        [](int c, int s) { return fmt::format("cam{}/step{:03}.png", c, s); },
        [&](int c, int s) { return rig_.CamFromAcq(c, s); });
    // Two points seen by two images each.
    for (int64_t id : {1, 2}) {
      ColmapPoint p;
      p.id = id;
      p.xyz = {0.01 * id, -0.02, 0.1};
      p.rgb = {10, 20, 30};
      p.error = 0.5;
      for (int img : {1, 2}) {
        auto& im = model_.images.at(img);
        Eigen::Vector2d uv;
        cams[0].Project(im.cam_from_world * p.xyz, &uv);
        p.track.emplace_back(img, int(im.points2d.size()));
        im.points2d.push_back(uv + Eigen::Vector2d(0.5, 0.5));
        im.point3d_ids.push_back(id);
      }
      model_.points[id] = p;
    }
  }
  void TearDown() override { fs::remove_all(dir_); }

  static void ExpectSame(const ColmapModel& a, const ColmapModel& b, double tol) {
    ASSERT_EQ(a.cameras.size(), b.cameras.size());
    ASSERT_EQ(a.images.size(), b.images.size());
    ASSERT_EQ(a.points.size(), b.points.size());
    for (const auto& [id, c] : a.cameras) {
      const auto& d = b.cameras.at(id);
      EXPECT_EQ(c.model, d.model);
      ASSERT_EQ(c.params.size(), d.params.size());
      for (size_t i = 0; i < c.params.size(); ++i) EXPECT_NEAR(c.params[i], d.params[i], tol);
    }
    for (const auto& [id, im] : a.images) {
      const auto& jm = b.images.at(id);
      EXPECT_EQ(im.name, jm.name);
      EXPECT_EQ(im.camera_id, jm.camera_id);
      EXPECT_LE(RotationAngleBetween(im.cam_from_world.rotation, jm.cam_from_world.rotation), tol);
      EXPECT_LE((im.cam_from_world.translation - jm.cam_from_world.translation).norm(), tol);
      EXPECT_EQ(im.point3d_ids, jm.point3d_ids);
    }
    for (const auto& [id, p] : a.points) EXPECT_LE((p.xyz - b.points.at(id).xyz).norm(), tol);
  }

  fs::path dir_;
  Rig rig_;
  ColmapModel model_;
};

TEST_F(ColmapTest, TextRoundTripIsExact) {
  WriteColmapText(model_, dir_ / "txt");
  // 17 digits round-trip doubles exactly; only the quaternion's renormalisation on reading
  // leaves a last-bit difference.
  ExpectSame(model_, ReadColmapText(dir_ / "txt"), 1e-15);
  EXPECT_EQ(model_.images.size(), 72u);
}

// The real COLMAP program loads our model, converts it to its binary format and back, and the
// result imports to the same cameras and poses within 1e-9.
TEST_F(ColmapTest, ColmapModelConverterLoadsAndRoundTrips) {
  ASSERT_FALSE(FindProgram("colmap").empty())
      << "colmap is missing: scripts/install-deps installs it";
  WriteColmapText(model_, dir_ / "txt");
  ColmapConvert(dir_ / "txt", dir_ / "bin", "BIN", dir_ / "to_bin.log");
  ASSERT_TRUE(fs::exists(dir_ / "bin" / "images.bin"));
  ColmapConvert(dir_ / "bin", dir_ / "back", "TXT", dir_ / "to_txt.log");
  const ColmapModel back = ReadColmapText(dir_ / "back");
  ExpectSame(model_, back, 1e-9);
  for (const auto& [id, c] : back.cameras) {
    const auto k = CameraIntrinsics::FromColmap(c.model, c.params, c.width, c.height, "back");
    const auto& orig = model_.cameras.at(id);
    const auto ko =
        CameraIntrinsics::FromColmap(orig.model, orig.params, orig.width, orig.height, "orig");
    for (int i = 0; i < kCameraNumParams; ++i) EXPECT_NEAR(k.params[i], ko.params[i], 1e-9);
  }
}

TEST_F(ColmapTest, MalformedFilesNameFileAndLine) {
  WriteColmapText(model_, dir_ / "m");
  auto expect_error = [&](const std::string& file, const std::string& from, const std::string& to,
                          const std::string& needle) {
    const fs::path p = dir_ / "m" / file;
    const std::string orig = ReadFile(p);
    std::string bad = orig;
    const size_t at = bad.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    bad.replace(at, from.size(), to);
    WriteFileAtomic(p, bad);
    try {
      ReadColmapText(dir_ / "m");
      ADD_FAILURE() << "no error for " << to;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
    WriteFileAtomic(p, orig);
  };
  expect_error("cameras.txt", "1 OPENCV 256 256", "1 FISHEYE 256 256", "FISHEYE");
  expect_error("cameras.txt", "1 OPENCV 256 256", "1 OPENCV -256 256", "WIDTH");
  expect_error("images.txt", " 1 cam0/step001.png", " 99 cam0/step001.png", "camera 99");
  expect_error("images.txt", " 1 cam0/step001.png", " x cam0/step001.png", "CAMERA_ID");
  expect_error("points3D.txt", "10 20 30", "10 20 300", "RGB");
  expect_error("points3D.txt", "10 20 30 0.5 1 0", "10 20 30 0.5 1", "pairs");
}

// Fields split on any C-locale whitespace, as operator>> splits them; the name is what follows
// CAMERA_ID. A vertical tab before the name once sent the name search past the end of the line
// (found by the colmap fuzz target), and a CRLF file's \r was kept in the name.
TEST_F(ColmapTest, NameAfterAnyWhitespace) {
  WriteColmapText(model_, dir_ / "m");
  const fs::path p = dir_ / "m" / "images.txt";
  std::string text = ReadFile(p);
  const size_t at = text.find(" 1 cam0/step001.png");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 19, "\v1\fcam0/step001.png \r");
  WriteFileAtomic(p, text);
  const ColmapModel m = ReadColmapText(dir_ / "m");
  int found = 0;
  for (const auto& [id, im] : m.images) found += im.name == "cam0/step001.png";
  EXPECT_EQ(found, 1);
  EXPECT_EQ(m.images.size(), model_.images.size());
}

TEST(Process, MissingProgramNamesIt) {
  try {
    RunProcess({"srf-no-such-program", "--help"}, "srf-no-such-package");
    FAIL();
  } catch (const RuntimeError& e) {
    EXPECT_NE(std::string(e.what()).find("srf-no-such-program"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("srf-no-such-package"), std::string::npos);
  }
  const ProcessResult r = RunProcess({"sh", "-c", "echo out; echo err >&2; exit 3"}, "dash");
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.output.find("out"), std::string::npos);
  EXPECT_NE(r.output.find("err"), std::string::npos);
  // Arguments are never interpreted by a shell.
  const ProcessResult echo = RunProcess({"echo", "$HOME; rm -rf /"}, "coreutils");
  EXPECT_EQ(echo.output, "$HOME; rm -rf /\n");
}

}  // namespace
}  // namespace srf::calibrate
