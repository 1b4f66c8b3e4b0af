#pragma once
// Visibility per view: the depth along the camera's z axis of the nearest
// surfel disc at each pixel (0 where no surfel), hull/visibility/<cam>/sSSS.exr (float Y). The
// renderer's ULR drops a view whose depth at a point's pixel is clearly in front of the point.
//
// Splatting: each surfel's disc (centre p0, normal n0, radius) is bounded on the image by the
// same projected-ball disc as the carving (build/hull.h), and every pixel inside the bound
// intersects its exact ray (lens distortion included, core Unproject) with the disc's plane; a
// hit within the radius writes its depth when nearer. Exact per pixel centre, hence
// conservative only up to a pixel's footprint.

#include <vector>

#include "core/camera.h"
#include "core/geometry.h"
#include "core/image.h"
#include "core/surfels.h"

namespace srf::build {

class DepthSplatter {
 public:
  // Precomputes the camera's pixel rays.
  explicit DepthSplatter(const CameraIntrinsics& camera);
  // The depth map of the surfels seen from cam_from_acq: one channel, metres, 0 = none.
  Image Render(const SurfelSet& surfels, const Rigid3d& cam_from_acq) const;

 private:
  CameraIntrinsics camera_;
  double stretch_ = 1;
  std::vector<float> rays_;  // x, y of the normalized ray per pixel
};

}  // namespace srf::build
