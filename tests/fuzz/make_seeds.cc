// Writes the binary seeds of the fuzz corpus (tests/fuzz/corpus/) with the project's own writers,
// so the seeds are valid files of the current formats: `srf_fuzz_seeds tests/fuzz/corpus`.
// The text seeds (rig, scene, warp files, meshes) are copies of configs/ and hand-written files.

#include <cstdio>
#include <string>

#include <fmt/format.h>
#include <opencv2/core.hpp>

#include "acquire/hdr.h"
#include "build/pca.h"
#include "calibrate/colmap.h"
#include "core/calibrated_rig.h"
#include "core/fs.h"
#include "core/image.h"
#include "core/rig.h"
#include "scan/reflectance_file.h"
#include "scan/surfels_ply.h"
#include "tests/build/synthetic_reflectance.h"

namespace {

using namespace srf;

// The seed of a target whose first byte picks the reader: that byte, then the file.
void WritePrefixed(const fs::path& path, char selector, const fs::path& file) {
  WriteFileAtomic(path, std::string(1, selector) + ReadFile(file));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s CORPUS_DIR\n", argv[0]);
    return 2;
  }
  const fs::path corpus = argv[1];
  const fs::path tmp = fs::temp_directory_path() / "srf-fuzz-seeds";
  fs::remove_all(tmp);
  fs::create_directories(tmp);

  // Surfels: a few on a sphere, one normal straight down.
  SurfelSet s;
  s.Resize(6);
  const Eigen::Vector3d normals[6] = {{1, 0, 0},  {-1, 0, 0}, {0, 1, 0},
                                      {0, -1, 0}, {0, 0, 1},  {0, 0, -1}};
  for (int i = 0; i < 6; ++i) {
    Eigen::Vector3d u, v;
    TangentFrame(normals[i], &u, &v);
    Eigen::Matrix3d r;
    r << u, v, normals[i];
    s.p0.col(i) = 0.05 * normals[i];
    s.SetFrame(i, r);
    s.radius[i] = 0.01;
    s.colour.col(i) << 200, uint8_t(40 * i), 30;
  }
  WriteSurfelsPly(corpus / "surfels_ply/six.ply", s);

  // Reflectance: two 16x16 views of the synthetic sphere under 4 lamps, 8x8 blocks.
  std::vector<CompressedView> views;
  for (int v = 0; v < 2; ++v) {
    const build::testing::SyntheticView sv = build::testing::MakeSphereView(16, 16, 4, v);
    views.push_back(build::CompressView(sv.lamps, sv.mask, build::PcaOptions{}));
  }
  WriteReflectanceFile(corpus / "reflectance/two_views.srfr", views);

  // Images: EXR RGB and Y, PNG 8-bit grey and 16-bit colour.
  Image rgb(8, 6, 3), grey(5, 4, 1);
  for (size_t i = 0; i < rgb.data.size(); ++i) rgb.data[i] = 0.01f * float(i);
  for (size_t i = 0; i < grey.data.size(); ++i) grey.data[i] = 0.5f + float(i);
  WriteExr(tmp / "rgb.exr", rgb);
  WriteExr(tmp / "y.exr", grey, ExrPixelType::kFloat);
  cv::Mat png8(4, 6, CV_8UC1), png16(3, 5, CV_16UC3);
  cv::randu(png8, 0, 255);
  cv::randu(png16, 0, 65535);
  WritePng(tmp / "grey8.png", png8);
  WritePng(tmp / "rgb16.png", png16);
  WritePrefixed(corpus / "image/rgb_half.exr", 0, tmp / "rgb.exr");
  WritePrefixed(corpus / "image/y_float.exr", 0, tmp / "y.exr");
  WritePrefixed(corpus / "image/grey8.png", 1, tmp / "grey8.png");
  WritePrefixed(corpus / "image/rgb16.png", 1, tmp / "rgb16.png");

  // JSON: a calibrated rig of the small rig cut to 2 steps, and a response curve.
  Rig rig = LoadRig(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml");
  rig.turntable.steps = 2;
  rig.cameras.resize(2);
  const CalibratedRig calib = CalibratedRig::FromRig(rig);
  WriteFileAtomic(corpus / "json/calibrated_rig.json",
                  std::string(1, 0) + CalibratedRigToJson(calib));
  WriteFileAtomic(
      corpus / "json/response.json",
      std::string(1, 1) + acquire::ResponseToJson(acquire::ResponseCurve::Linear(64, 3, 2, 60)));

  // COLMAP: the same two cameras and steps as a text model, the three files joined by "@@@".
  std::vector<CameraIntrinsics> cams;
  for (const CalibratedCamera& c : calib.cameras) cams.push_back(c.intrinsics);
  const calibrate::ColmapModel model = calibrate::MakeColmapModel(
      cams, calib.steps, [](int c, int st) { return fmt::format("c{}_s{}.png", c, st); },
      [&](int c, int st) { return calib.cam_from_acq[calib.ViewIndex(c, st)]; });
  calibrate::WriteColmapText(model, tmp / "colmap");
  WriteFileAtomic(corpus / "colmap/two_cameras.txt",
                  ReadFile(tmp / "colmap/cameras.txt") + "\n@@@\n" +
                      ReadFile(tmp / "colmap/images.txt") + "\n@@@\n" +
                      ReadFile(tmp / "colmap/points3D.txt"));
  fs::remove_all(tmp);
  std::printf("wrote the binary seeds into %s\n", corpus.c_str());
  return 0;
}
