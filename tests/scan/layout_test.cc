#include "scan/layout.h"

#include <gtest/gtest.h>

namespace srf::layout {
namespace {

// Every kind of path against its row of docs/FORMATS.md ("The scan folder's files").
TEST(Layout, PathsAreTheDocumentedOnes) {
  EXPECT_STREQ(kManifest, "scan.json");
  EXPECT_STREQ(kLock, ".lock");
  EXPECT_STREQ(kDigestCache, ".digests.json");
  EXPECT_EQ(Listing("build-hull"), "listings/build-hull.sha256");
  EXPECT_STREQ(kRig, "rig.yaml");
  EXPECT_STREQ(kJournal, "journal.jsonl");
  EXPECT_EQ(Response("cam0"), "response/cam0.json");
  EXPECT_EQ(BackgroundImage("cam1", 3), "background/cam1/s003.exr");
  EXPECT_EQ(Exr(BacklitStem("cam1", 0)), "background/cam1/s000_backlit.exr");
  EXPECT_EQ(TargetImage("cam2", 12), "targets/target/cam2/s012.exr");
  EXPECT_EQ(SphereImage("cam0", 1, 7), "targets/sphere/cam0/a01_l07.exr");
  EXPECT_EQ(HdrImage("cam1", 1, 0, 2), "hdr/cam1/s001_a00_l02.exr");
  EXPECT_EQ(HdrImage("cam1", 1, 0, 2), Exr(HdrStem("cam1", 1, 0, 2)));
  EXPECT_EQ(FlagsPng(HdrStem("cam0", 0, 0, 0)), "hdr/cam0/s000_a00_l00.flags.png");
  EXPECT_EQ(RawFrame(HdrStem("cam0", 0, 0, 0), 3), "raw/hdr/cam0/s000_a00_l00_e3.png");
  EXPECT_STREQ(kTargetImages, "targets/target");
  EXPECT_STREQ(kSphereImages, "targets/sphere");

  EXPECT_STREQ(kCalibratedRig, "calib/rig.json");
  EXPECT_STREQ(kCalibReport, "calib/report.json");
  EXPECT_STREQ(kCalibResiduals, "calib/residuals.png");
  EXPECT_STREQ(kCeresReport, "calib/ceres.txt");
  EXPECT_STREQ(kColmapModel, "calib/colmap");
  EXPECT_STREQ(kColmapReport, "calib/colmap_report.json");
  EXPECT_STREQ(kColmapSfm, "calib/colmap_sfm");

  EXPECT_EQ(Mask("cam3", 2), "hull/masks/cam3/s002.png");
  EXPECT_STREQ(kMaskSheet, "hull/masks.png");
  EXPECT_STREQ(kHullMesh, "hull/hull.ply");
  EXPECT_STREQ(kSurfels, "hull/surfels.ply");
  EXPECT_EQ(VisibilityMap("cam3", 2), "hull/visibility/cam3/s002.exr");
  EXPECT_STREQ(kReflectance, "srf/reflectance.srfr");
  EXPECT_EQ(ViewPartFile(12), "srf/parts/v000012.srfv");
  EXPECT_EQ(ShardMarkerFile(Shard{1, 4}), "srf/parts/shard-1-of-4.json");

  EXPECT_EQ(RenderFrames("wave"), "render/wave");
  EXPECT_EQ(RenderVideo("wave"), "render/wave.mp4");
  EXPECT_EQ(RenderSheet("wave"), "render/wave_contact_sheet.png");
  EXPECT_STREQ(kSlurm, "slurm");
  EXPECT_STREQ(kReportPage, "report/index.html");
  EXPECT_STREQ(kTruthReport, "report/truth.json");
  EXPECT_EQ(TruthMask("cam1", 3), "truth/masks/cam1/s003.png");
}

// Every file path lies below the folder that stands for its kind in a stage record.
TEST(Layout, FilesLieInTheirFolders) {
  auto below = [](const std::string& path, const std::string& folder) {
    return path.rfind(folder + "/", 0) == 0;
  };
  EXPECT_TRUE(below(Response("c"), kResponses));
  EXPECT_TRUE(below(BackgroundImage("c", 0), kBackgrounds));
  EXPECT_TRUE(below(TargetImage("c", 0), kTargets));
  EXPECT_TRUE(below(SphereImage("c", 0, 0), kTargets));
  EXPECT_TRUE(below(HdrImage("c", 0, 0, 0), kHdr));
  EXPECT_TRUE(below(RawFrame("x", 0), kRaw));
  for (const char* f : {kCalibratedRig, kCalibReport, kCalibResiduals, kCeresReport, kColmapModel,
                        kColmapReport, kColmapSfm})
    EXPECT_TRUE(below(f, kCalib)) << f;
  EXPECT_TRUE(below(Mask("c", 0), kMasks));
  EXPECT_TRUE(below(VisibilityMap("c", 0), kVisibility));
  for (const char* f : {kMasks, kMaskSheet, kHullMesh, kSurfels, kVisibility})
    EXPECT_TRUE(below(f, kHull)) << f;
  EXPECT_TRUE(below(kReflectance, kSrf));
  EXPECT_TRUE(below(ViewPartFile(0), kParts));
  EXPECT_TRUE(below(ShardMarkerFile(Shard{0, 2}), kParts));
  EXPECT_TRUE(below(RenderFrames("a"), kRender));
  EXPECT_TRUE(below(kReportPage, kReport));
  EXPECT_TRUE(below(kTruthReport, kReport));
  EXPECT_TRUE(below(TruthMask("c", 0), kTruth));
}

}  // namespace
}  // namespace srf::layout
