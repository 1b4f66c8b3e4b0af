#include "core/camera.h"

#include <cmath>

#include <fmt/format.h>

#include "core/error.h"

namespace srf {

CameraIntrinsics CameraIntrinsics::Pinhole(int width, int height, double fx, double fy, double cx,
                                           double cy) {
  CameraIntrinsics c;
  c.width = width;
  c.height = height;
  c.params = {fx, fy, cx, cy, 0, 0, 0, 0, 0};
  return c;
}

bool CameraIntrinsics::HasDistortion() const {
  for (int i = 4; i < kCameraNumParams; ++i)
    if (params[i] != 0.0) return true;
  return false;
}

bool CameraIntrinsics::Project(const Eigen::Vector3d& p_in_cam, Eigen::Vector2d* uv) const {
  if (!(p_in_cam.z() > 0)) return false;
  ProjectPoint(params.data(), p_in_cam.data(), uv->data());
  return true;
}

Eigen::Vector3d CameraIntrinsics::Unproject(const Eigen::Vector2d& uv) const {
  const double xd = (uv.x() - cx()) / fx();
  const double yd = (uv.y() - cy()) / fy();
  double x = xd, y = yd;
  if (HasDistortion()) {
    // Newton on f(x, y) = distort(x, y) - (xd, yd) with a central-difference Jacobian.
    for (int it = 0; it < 50; ++it) {
      double fx0, fy0;
      DistortNormalized(params.data(), x, y, &fx0, &fy0);
      const double ex = fx0 - xd, ey = fy0 - yd;
      if (ex * ex + ey * ey < 1e-28) break;
      const double h = 1e-7;
      double ax, ay, bx, by, cx1, cy1, dx, dy;
      DistortNormalized(params.data(), x + h, y, &ax, &ay);
      DistortNormalized(params.data(), x - h, y, &bx, &by);
      DistortNormalized(params.data(), x, y + h, &cx1, &cy1);
      DistortNormalized(params.data(), x, y - h, &dx, &dy);
      const double j00 = (ax - bx) / (2 * h), j10 = (ay - by) / (2 * h);
      const double j01 = (cx1 - dx) / (2 * h), j11 = (cy1 - dy) / (2 * h);
      const double det = j00 * j11 - j01 * j10;
      if (std::abs(det) < 1e-300) break;
      x -= (j11 * ex - j01 * ey) / det;
      y -= (-j10 * ex + j00 * ey) / det;
    }
  }
  return {x, y, 1.0};
}

std::string CameraIntrinsics::ColmapModel() const {
  return params[8] == 0.0 ? "OPENCV" : "FULL_OPENCV";
}

std::vector<double> CameraIntrinsics::ColmapParams() const {
  std::vector<double> p = {params[0], params[1], params[2] + 0.5, params[3] + 0.5,
                           params[4], params[5], params[6],       params[7]};
  if (ColmapModel() == "FULL_OPENCV") {
    p.push_back(params[8]);
    p.insert(p.end(), {0.0, 0.0, 0.0});
  }
  return p;
}

CameraIntrinsics CameraIntrinsics::FromColmap(const std::string& model,
                                              const std::vector<double>& p, int width, int height,
                                              const std::string& where) {
  auto need = [&](size_t n) {
    if (p.size() != n)
      throw InputError(
          where, "params",
          fmt::format("COLMAP model {} takes {} parameters, got {}", model, n, p.size()));
  };
  if (width <= 0 || height <= 0)
    throw InputError(where, "width/height", "expected positive image dimensions");
  CameraIntrinsics c;
  c.width = width;
  c.height = height;
  auto set = [&](double fx, double fy, double cx, double cy) {
    c.params[0] = fx;
    c.params[1] = fy;
    c.params[2] = cx - 0.5;
    c.params[3] = cy - 0.5;
  };
  if (model == "SIMPLE_PINHOLE") {
    need(3);
    set(p[0], p[0], p[1], p[2]);
  } else if (model == "PINHOLE") {
    need(4);
    set(p[0], p[1], p[2], p[3]);
  } else if (model == "SIMPLE_RADIAL") {
    need(4);
    set(p[0], p[0], p[1], p[2]);
    c.params[4] = p[3];
  } else if (model == "RADIAL") {
    need(5);
    set(p[0], p[0], p[1], p[2]);
    c.params[4] = p[3];
    c.params[5] = p[4];
  } else if (model == "OPENCV") {
    need(8);
    set(p[0], p[1], p[2], p[3]);
    for (int i = 4; i < 8; ++i) c.params[i] = p[i];
  } else if (model == "FULL_OPENCV") {
    need(12);
    if (p[9] != 0.0 || p[10] != 0.0 || p[11] != 0.0)
      throw InputError(where, "params",
                       "FULL_OPENCV with rational terms k4..k6 is not representable; expected "
                       "k4 = k5 = k6 = 0");
    set(p[0], p[1], p[2], p[3]);
    for (int i = 4; i < 9; ++i) c.params[i] = p[i];
  } else {
    throw InputError(where, "model",
                     fmt::format("expected one of SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, "
                                 "OPENCV, FULL_OPENCV; got \"{}\"",
                                 model));
  }
  for (double v : c.params)
    if (!std::isfinite(v)) throw InputError(where, "params", "expected finite numbers");
  return c;
}

}  // namespace srf
