#include "build/visibility.h"

#include <algorithm>
#include <cmath>

#include "build/hull.h"
#include "core/check.h"

namespace srf::build {

DepthSplatter::DepthSplatter(const CameraIntrinsics& camera)
    : camera_(camera), stretch_(DistortionStretch(camera)) {
  rays_.resize(size_t(camera.width) * camera.height * 2);
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x) {
      const Eigen::Vector3d r = camera.Unproject(Eigen::Vector2d(x, y));
      rays_[2 * (size_t(y) * camera.width + x)] = float(r.x());
      rays_[2 * (size_t(y) * camera.width + x) + 1] = float(r.y());
    }
}

Image DepthSplatter::Render(const SurfelSet& surfels, const Rigid3d& cam_from_acq) const {
  const int w = camera_.width, h = camera_.height;
  Image depth(w, h, 1);
  const Eigen::Matrix3d rot = cam_from_acq.RotationMatrix();
  const double f = std::max(camera_.fx(), camera_.fy());
  for (int64_t i = 0; i < surfels.size(); ++i) {
    const Eigen::Vector3d pc = rot * surfels.p0.col(i) + cam_from_acq.translation;
    const double radius = surfels.radius[i];
    const double zmin = pc.z() - radius;
    if (zmin <= 1e-6) continue;
    Eigen::Vector2d uv;
    if (!camera_.Project(pc, &uv)) continue;
    const double x = pc.x() / pc.z(), y = pc.y() / pc.z(), t = radius / zmin;
    const double ex = std::abs(x) + t, ey = std::abs(y) + t;
    const double r_px = f * stretch_ * std::sqrt(1 + ex * ex + ey * ey) * t + 1;
    const int x0 = std::max(0, int(std::floor(uv.x() - r_px)));
    const int x1 = std::min(w - 1, int(std::ceil(uv.x() + r_px)));
    const int y0 = std::max(0, int(std::floor(uv.y() - r_px)));
    const int y1 = std::min(h - 1, int(std::ceil(uv.y() + r_px)));
    if (x0 > x1 || y0 > y1) continue;
    const Eigen::Vector3d n = rot * surfels.Normal(i);
    const double np = n.dot(pc), r2 = radius * radius;
    for (int py = y0; py <= y1; ++py)
      for (int px = x0; px <= x1; ++px) {
        const float* ray = &rays_[2 * (size_t(py) * w + px)];
        const Eigen::Vector3d d(ray[0], ray[1], 1.0);
        const double denom = n.dot(d);
        if (std::abs(denom) < 1e-9) continue;
        const double z = np / denom;
        if (z <= 0 || (z * d - pc).squaredNorm() > r2) continue;
        float& out = depth.data[size_t(py) * w + px];
        if (out == 0 || z < out) out = float(z);
      }
  }
  return depth;
}

}  // namespace srf::build
