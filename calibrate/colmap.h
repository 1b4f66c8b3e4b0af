#pragma once
// The COLMAP bridge. COLMAP 3.8 (Debian `colmap`) is a program, so the bridge speaks its text
// model: cameras.txt (CAMERA_ID MODEL WIDTH HEIGHT PARAMS...), images.txt (IMAGE_ID QW QX QY QZ
// TX TY TZ CAMERA_ID NAME, then a line of X Y POINT3D_ID triplets; the pose is cam_from_world)
// and points3D.txt (POINT3D_ID X Y Z R G B ERROR then IMAGE_ID POINT2D_IDX pairs). Pixel centres
// differ by half a pixel (core/camera.h converts). The world of an exported scan is its acq frame.

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/fs.h"
#include "core/geometry.h"
#include "core/rig.h"

namespace srf::calibrate {

struct ColmapCamera {
  int id = 0;
  std::string model;
  int width = 0, height = 0;
  std::vector<double> params;
};

struct ColmapImage {
  int id = 0;
  int camera_id = 0;
  std::string name;
  Rigid3d cam_from_world;
  std::vector<Eigen::Vector2d> points2d;
  std::vector<int64_t> point3d_ids;  // -1 where the observation has no 3D point
};

struct ColmapPoint {
  int64_t id = 0;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  std::array<uint8_t, 3> rgb{};
  double error = 0;
  std::vector<std::pair<int, int>> track;  // (image id, point2d index)
};

struct ColmapModel {
  std::map<int, ColmapCamera> cameras;
  std::map<int, ColmapImage> images;
  std::map<int64_t, ColmapPoint> points;
};

// One COLMAP camera per rig camera (id = index + 1) and one image per view (camera c at table
// step s, id = c * steps + s + 1), named by `name_of(c, s)`, posed by `cam_from_acq(c, s)`.
template <typename NameFn, typename PoseFn>
ColmapModel MakeColmapModel(const std::vector<CameraIntrinsics>& cameras, int steps, NameFn name_of,
                            PoseFn cam_from_acq) {
  ColmapModel m;
  for (int c = 0; c < int(cameras.size()); ++c) {
    ColmapCamera cc;
    cc.id = c + 1;
    cc.model = cameras[c].ColmapModel();
    cc.width = cameras[c].width;
    cc.height = cameras[c].height;
    cc.params = cameras[c].ColmapParams();
    m.cameras[cc.id] = cc;
    for (int s = 0; s < steps; ++s) {
      ColmapImage im;
      im.id = c * steps + s + 1;
      im.camera_id = cc.id;
      im.name = name_of(c, s);
      im.cam_from_world = cam_from_acq(c, s);
      m.images[im.id] = im;
    }
  }
  return m;
}

// Writes cameras.txt, images.txt and points3D.txt into `dir` (created), each atomically, with
// 17 significant digits so a round trip is exact.
void WriteColmapText(const ColmapModel& model, const fs::path& dir);
// Reads a text model; every malformed line is an InputError naming the file and line.
ColmapModel ReadColmapText(const fs::path& dir);

// Runs `colmap model_converter` (text or binary output), with an argument vector; the log goes
// to log_path. Throws RuntimeError when COLMAP is missing or fails.
void ColmapConvert(const fs::path& input, const fs::path& output, const std::string& output_type,
                   const fs::path& log_path);

}  // namespace srf::calibrate
