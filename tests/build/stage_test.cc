#include "build/stage.h"

#include <unistd.h>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "build/silhouette.h"
#include "build/verify.h"
#include "core/calibrated_rig.h"
#include "core/error.h"
#include "scan/layout.h"
#include "scan/reflectance_file.h"
#include "scan/scan_folder.h"
#include "tests/build/sim_fixture.h"

namespace srf::build {
namespace {

TEST(Silhouette, ShadowsOnTheTableAreNotTheObject) {
  Image bg(32, 32, 3);
  for (size_t i = 0; i < bg.pixels(); ++i)
    bg.data[3 * i] = 0.2f, bg.data[3 * i + 1] = 0.18f, bg.data[3 * i + 2] = 0.15f;
  SilhouetteBuilder b(bg, {});
  for (int lamp = 0; lamp < 2; ++lamp) {
    Image img = bg;
    // Under one lamp, dimmer plate everywhere (one lamp of several) with a hard shadow.
    for (float& v : img.data) v *= 0.5f;
    for (int y = 0; y < 32; ++y)
      for (int x = 0; x < 32; ++x) {
        if (x >= 20 + 6 * lamp && x < 26 + 6 * lamp)
          for (int c = 0; c < 3; ++c) img.at(x, y, c) *= 0.2f;  // shadow moves with the lamp
        if (x >= 8 && x < 16 && y >= 8 && y < 16) {
          // The object: a dark blue, lit only by lamp 1.
          img.at(x, y, 0) = lamp ? 0.02f : 0.001f;
          img.at(x, y, 1) = lamp ? 0.03f : 0.001f;
          img.at(x, y, 2) = lamp ? 0.3f : 0.002f;
        }
      }
    b.AddLamp(img, "lamp");
  }
  const cv::Mat m = b.Finish();
  EXPECT_EQ(cv::countNonZero(m(cv::Rect(8, 8, 8, 8))), 64);
  EXPECT_EQ(cv::countNonZero(m), 64);
}

TEST(Silhouette, MatchesTheTrueMasksOfTheDoll) {
  const fs::path dir =
      fs::temp_directory_path() / fmt::format("srf_silhouette_doll_{}", ::getpid());
  fs::remove_all(dir);
  const std::string text = testing::SmallRigYaml(2, 2, 96, "doll");
  auto world = sim::SimWorld::FromRig(ParseRig(YAML::Load(text), "small.yaml"));
  sim::WriteTruthScan(*world, text, dir);
  const CalibratedRig rig = LoadCalibratedRig(dir / layout::kCalibratedRig);
  int64_t truth_pixels = 0, missed = 0, missed_far = 0, extra = 0;
  for (int v = 0; v < rig.NumViews(); ++v) {
    const std::string cam = rig.cameras[rig.CameraOfView(v)].id;
    const int step = rig.StepOfView(v);
    const Image bg = ReadExr(dir / layout::BackgroundImage(cam, step));
    SilhouetteBuilder b(bg, {});
    for (int d = 0; d < rig.NumLampDirections(); ++d)
      b.AddLamp(ReadExr(dir / layout::HdrImage(cam, step, d / rig.lamps_per_position,
                                               d % rig.lamps_per_position)),
                "hdr");
    const cv::Mat m = b.Finish();
    const cv::Mat truth = ReadPng(dir / layout::TruthMask(cam, step));
    cv::Mat grown, m_grown;
    cv::dilate(truth, grown, cv::Mat::ones(3, 3, CV_8U));
    cv::dilate(m, m_grown, cv::Mat::ones(3, 3, CV_8U));
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x) {
        truth_pixels += truth.at<uint8_t>(y, x) != 0;
        missed += truth.at<uint8_t>(y, x) && !m.at<uint8_t>(y, x);
        missed_far += truth.at<uint8_t>(y, x) && !m_grown.at<uint8_t>(y, x);
        extra += m.at<uint8_t>(y, x) && !grown.at<uint8_t>(y, x);
      }
  }
  std::printf(
      "silhouettes: %lld true pixels, %lld missed (%lld beyond a pixel of the silhouette), %lld "
      "beyond a pixel of the truth\n",
      (long long)truth_pixels, (long long)missed, (long long)missed_far, (long long)extra);
  // Misses only at the edge (mixed pixels of parts no lamp lights), which the carving's margin
  // of a pixel covers.
  EXPECT_LE(double(missed), 5e-3 * double(truth_pixels));
  EXPECT_EQ(missed_far, 0);
  EXPECT_LE(double(extra), 1e-3 * double(truth_pixels));
  fs::remove_all(dir);
}

// The previews held for the contact sheet are of the size the sheet shows them: 128 pixels while
// the sheet fits 4096, less beyond, so their memory does not grow with the views.
TEST(Silhouette, ContactSheetPreviewsShrinkToTheSheet) {
  EXPECT_EQ(ContactSheetPreviewSide(72, 6, 340, 258), 128);
  EXPECT_EQ(ContactSheetPreviewSide(12, 6, 1360, 1032), 128);
  for (const int views : {432, 864, 1728}) {
    const int side = ContactSheetPreviewSide(views, 6, 340, 258);
    EXPECT_LT(side, 128) << views;
    const cv::Mat preview(side * 258 / 340, side, CV_8UC3, cv::Scalar(90, 90, 90));
    const cv::Mat mask(preview.size(), CV_8UC1, cv::Scalar(255));
    const cv::Mat sheet = ContactSheet(std::vector<cv::Mat>(size_t(views), preview),
                                       std::vector<cv::Mat>(size_t(views), mask), 6);
    EXPECT_LE(sheet.rows, 4096 + views / 6 + 1) << views;  // cells of at most 4096 in all
    // The sheet shrinks them by less than a tenth: nothing much larger is held than it shows.
    const int cell = (sheet.rows - 1) / (views / 6) - 1;
    EXPECT_GT(cell, 0.9 * preview.rows) << views;
  }
}

TEST(Silhouette, GlassNeedsTheBacklight) {
  // The mug (configs/scenes/mug.yaml): under the lamps its glass shows the dark backdrop and is
  // lost; against the backlit plate it passes less light than the plate (and none near its rim),
  // so the backlit pair finds it.
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_silhouette_mug_{}", ::getpid());
  fs::remove_all(dir);
  const std::string text = testing::SmallRigYaml(2, 2, 96, "mug");
  auto world = sim::SimWorld::FromRig(ParseRig(YAML::Load(text), "small.yaml"));
  sim::WriteTruthScan(*world, text, dir);
  const CalibratedRig rig = LoadCalibratedRig(dir / layout::kCalibratedRig);
  int64_t truth_pixels = 0, missed_lamps = 0, missed = 0, missed_far = 0, extra = 0;
  for (int v = 0; v < rig.NumViews(); ++v) {
    const int c = rig.CameraOfView(v), step = rig.StepOfView(v);
    const std::string cam = rig.cameras[c].id;
    const Image bg = ReadExr(dir / layout::BackgroundImage(cam, step));
    SilhouetteBuilder b(bg, {});
    for (int d = 0; d < rig.NumLampDirections(); ++d)
      b.AddLamp(ReadExr(dir / layout::HdrImage(cam, step, d / rig.lamps_per_position,
                                               d % rig.lamps_per_position)),
                "hdr");
    const cv::Mat lamps_only = b.Finish();
    b.AddBacklit(world->RenderView(c, step, -1, true),
                 ReadExr(dir / layout::BacklitImage(cam, step)), "backlit");
    const cv::Mat m = b.Finish();
    const cv::Mat truth = testing::TrueMask(*world, c, step);
    cv::Mat grown, m_grown;
    cv::dilate(truth, grown, cv::Mat::ones(3, 3, CV_8U));
    cv::dilate(m, m_grown, cv::Mat::ones(3, 3, CV_8U));
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x) {
        const bool t = truth.at<uint8_t>(y, x) != 0;
        truth_pixels += t;
        missed_lamps += t && !lamps_only.at<uint8_t>(y, x);
        missed += t && !m.at<uint8_t>(y, x);
        missed_far += t && !m_grown.at<uint8_t>(y, x);
        extra += m.at<uint8_t>(y, x) && !grown.at<uint8_t>(y, x);
      }
  }
  std::printf(
      "[ figure ] mug silhouettes: %lld true pixels; lamps only miss %lld, with the backlight "
      "%lld (%lld beyond a pixel), %lld beyond a pixel of the truth\n",
      (long long)truth_pixels, (long long)missed_lamps, (long long)missed, (long long)missed_far,
      (long long)extra);
  EXPECT_GT(double(missed_lamps), 0.1 * double(truth_pixels));
  EXPECT_LE(double(missed), 5e-3 * double(truth_pixels));
  EXPECT_LE(double(missed_far), 1e-3 * double(truth_pixels));
  EXPECT_LE(double(extra), 1e-3 * double(truth_pixels));
  fs::remove_all(dir);
}

class BuildStage : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / fmt::format("srf_build_stage_{}", ::getpid()));
    fs::remove_all(*dir_);
    const std::string text = testing::SmallRigYaml(3, 6, 128, "doll");
    auto world = sim::SimWorld::FromRig(ParseRig(YAML::Load(text), "small.yaml"));
    sim::WriteTruthScan(*world, text, *dir_);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static fs::path* dir_;
};
fs::path* BuildStage::dir_ = nullptr;

TEST_F(BuildStage, BuildsCompressesSkipsAndVerifies) {
  BuildOptions o;
  o.hull.depth = 6;
  const BuildReport r = RunBuild(*dir_, o, Force::kIfStale);
  std::printf("%s", r.Summary().c_str());
  EXPECT_EQ(r.ran.size(), 4u);
  for (const char* f :
       {"hull/masks.png", "hull/hull.ply", "hull/surfels.ply", "hull/visibility/cam3/s002.exr",
        "hull/masks/cam0/s001.png", "srf/reflectance.srfr"})
    EXPECT_TRUE(fs::exists(*dir_ / f)) << f;
  EXPECT_GT(r.surfels, 1000);
  EXPECT_GT(r.coloured, r.surfels * 3 / 4);
  // Compression: at least 10x against the float RGB images, with the error target met.
  ASSERT_TRUE(r.compressed);
  EXPECT_GE(r.pca.total.Ratio(), 10.0);
  EXPECT_TRUE(r.pca.TargetMet());
  EXPECT_EQ(r.pca.views.size(), 18u);
  for (const auto& v : r.pca.views) EXPECT_GT(v.Psnr(), 30.0);
  // The visibility map sees the surfels where the object is.
  const Image depth = ReadExr(*dir_ / layout::VisibilityMap("cam3", 2));
  const cv::Mat mask = ReadPng(*dir_ / layout::Mask("cam3", 2));
  int64_t inside = 0, covered = 0;
  for (int y = 0; y < mask.rows; ++y)
    for (int x = 0; x < mask.cols; ++x)
      if (mask.at<uint8_t>(y, x)) ++inside, covered += depth.at(x, y, 0) > 0;
  EXPECT_GE(double(covered), 0.98 * double(inside));
  // Unchanged: every step is skipped; verify finds nothing wrong.
  const BuildReport again = RunBuild(*dir_, o, Force::kIfStale);
  EXPECT_TRUE(again.ran.empty());
  EXPECT_EQ(again.skipped.size(), 4u);
  VerifyReport vr = VerifyScan(*dir_);
  EXPECT_TRUE(vr.ok()) << vr.Summary();
  EXPECT_GT(vr.files_checked, 18 * 24);
  // A changed option reruns its step and what follows only when their inputs changed.
  o.pca.pca_error = 0.02;
  const BuildReport pca_only = RunBuild(*dir_, o, Force::kIfStale);
  ASSERT_EQ(pca_only.ran.size(), 1u);
  EXPECT_EQ(pca_only.ran[0], "build-reflectance");

  // Damage: a flipped byte in a chunk of the reflectance file, a missing mask.
  const fs::path srfr = *dir_ / layout::kReflectance;
  std::string bytes = ReadFile(srfr);
  bytes[bytes.size() / 2] ^= 0x10;
  WriteFileAtomic(srfr, bytes);
  fs::remove(*dir_ / layout::Mask("cam2", 0));
  vr = VerifyScan(*dir_);
  const std::string summary = vr.Summary();
  EXPECT_FALSE(vr.ok());
  EXPECT_NE(summary.find("hull/masks/cam2/s000.png: missing"), std::string::npos) << summary;
  EXPECT_NE(summary.find("srf/reflectance.srfr: changed since build-reflectance ran (its SHA-256 "
                         "differs from the one recorded); rerun build-reflectance: srf build "),
            std::string::npos)
      << summary;
  EXPECT_NE(summary.find("view "), std::string::npos) << summary;  // the chunk's CRC names it
  // --force rebuilds everything and the scan verifies again.
  const BuildReport forced = RunBuild(*dir_, o, Force::kAlways);
  EXPECT_EQ(forced.ran.size(), 4u);
  vr = VerifyScan(*dir_);
  EXPECT_TRUE(vr.ok()) << vr.Summary();
}

TEST(BuildStageInput, WithoutCalibrationSaysToRunCalibrate) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_build_nocalib_{}", ::getpid());
  fs::remove_all(dir);
  ScanFolder::Create(dir);
  try {
    RunBuild(dir, {}, Force::kIfStale);
    FAIL() << "built without calibration";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("srf calibrate"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace srf::build
