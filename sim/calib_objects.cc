#include "sim/calib_objects.h"

#include <cmath>
#include <list>
#include <memory>
#include <mutex>
#include <numbers>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/parallel.h"

namespace srf::sim {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr float kMirrorReflectance = 0.9f;
constexpr double kDark = 0.04, kLight = 0.85, kBack = 0.3;

// Integral from 0 to w of the square wave that is +1 on [2k, 2k+1) and -1 on [2k+1, 2k+2).
double SquareWaveIntegral(double w) {
  const double f = w - 2 * std::floor(w / 2);
  return f < 1 ? f : 2 - f;
}

// The square wave box-filtered over [w - h/2, w + h/2].
double FilteredSquareWave(double w, double h) {
  if (h < 1e-9) return (int64_t(std::floor(w)) & 1) ? -1.0 : 1.0;
  return (SquareWaveIntegral(w + h / 2) - SquareWaveIntegral(w - h / 2)) / h;
}

// Unit rays through every pixel centre, in the camera frame; the last few cameras' rays are
// kept, because a capture renders many images of each camera.
std::shared_ptr<const std::vector<Eigen::Vector3d>> PixelRays(const CameraIntrinsics& camera) {
  static std::mutex mu;
  static std::list<std::pair<CameraIntrinsics, std::shared_ptr<const std::vector<Eigen::Vector3d>>>>
      cache;
  auto same = [&](const CameraIntrinsics& c) {
    return c.width == camera.width && c.height == camera.height && c.params == camera.params;
  };
  {
    std::lock_guard lock(mu);
    for (const auto& [c, rays] : cache)
      if (same(c)) return rays;
  }
  auto rays = std::make_shared<std::vector<Eigen::Vector3d>>(size_t(camera.width) * camera.height);
  ParallelFor(camera.height, [&](int64_t y) {
    for (int x = 0; x < camera.width; ++x)
      (*rays)[size_t(y) * camera.width + x] =
          camera.Unproject(Eigen::Vector2d(x, double(y))).normalized();
  });
  std::lock_guard lock(mu);
  cache.emplace_front(camera, rays);
  if (cache.size() > 8) cache.pop_back();
  return rays;
}

// d ray / d pixel at (x, y) by differences of the neighbouring pixel rays.
void RayDerivatives(const std::vector<Eigen::Vector3d>& rays, int w, int h, int x, int y,
                    Eigen::Vector3d* ddx, Eigen::Vector3d* ddy) {
  const int x0 = std::max(0, x - 1), x1 = std::min(w - 1, x + 1);
  const int y0 = std::max(0, y - 1), y1 = std::min(h - 1, y + 1);
  *ddx = (rays[size_t(y) * w + x1] - rays[size_t(y) * w + x0]) / std::max(1, x1 - x0);
  *ddy = (rays[size_t(y1) * w + x] - rays[size_t(y0) * w + x]) / std::max(1, y1 - y0);
}

void Blur(Image* img, double psf_px) {
  if (psf_px <= 0) return;
  cv::Mat m(img->height, img->width, CV_32FC3, img->data.data());
  cv::GaussianBlur(m, m, cv::Size(0, 0), psf_px, psf_px, cv::BORDER_REPLICATE);
}

}  // namespace

Rigid3d TargetPoseInAcq(const TargetConfig& target, const TargetPose& pose) {
  if (target.type != TargetType::kChessboard)
    throw InputError("<rig>", "target.type",
                     fmt::format("a chessboard (the simulator does not render \"{}\" targets)",
                                 NameOf(target.type)));
  const double t = pose.tilt_deg * kDeg, a = pose.yaw_deg * kDeg;
  const Eigen::Vector3d front(std::cos(t) * std::cos(a), std::cos(t) * std::sin(a), std::sin(t));
  // OpenCV's board frame: z into the board (away from a viewer of the front), x horizontal (to
  // the right seen from the front), y = z x x (down the front).
  const Eigen::Vector3d z = -front;
  const Eigen::Vector3d x(-std::sin(a), std::cos(a), 0);
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R;
  R << x, y, z;
  const Eigen::Vector3d centre_in_target((target.cols - 1) * target.square_m / 2,
                                         (target.rows - 1) * target.square_m / 2, 0);
  return Rigid3d::FromMatrix(R, pose.center_m - R * centre_in_target);
}

Image RenderTarget(const CameraIntrinsics& camera, const Rigid3d& cam_from_acq,
                   const TargetConfig& target, const Rigid3d& acq_from_target,
                   const std::vector<LampLight>& lamps, const Eigen::Vector3f& backdrop,
                   double psf_px) {
  const int w = camera.width, h = camera.height;
  Image img(w, h, 3);
  const auto rays_ptr = PixelRays(camera);
  const std::vector<Eigen::Vector3d>& rays = *rays_ptr;
  const Rigid3d target_from_cam = (cam_from_acq * acq_from_target).Inverse();
  const Eigen::Matrix3d R = target_from_cam.rotation.toRotationMatrix();
  const Eigen::Vector3d o = target_from_cam.translation;  // camera centre in the target frame
  const bool front = o.z() < 0;
  const Eigen::Matrix3d R_acq = acq_from_target.rotation.toRotationMatrix();
  const Eigen::Vector3d n_acq = R_acq.col(2) * (front ? -1.0 : 1.0);
  const double s = target.square_m;
  const double cols = target.cols, rows = target.rows;
  // (u, v) in squares where a ray in the camera frame meets the board plane; false if it misses.
  auto hit = [&](const Eigen::Vector3d& ray, double* u, double* v) {
    const Eigen::Vector3d d = R * ray;
    if (std::abs(d.z()) < 1e-12) return false;
    const double t = -o.z() / d.z();
    if (t <= 0) return false;
    *u = (o.x() + t * d.x()) / s;
    *v = (o.y() + t * d.y()) / s;
    return true;
  };
  constexpr double kOffsets[2] = {-0.25, 0.25};
  ParallelFor(h, [&](int64_t y) {
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector3d& r = rays[size_t(y) * w + x];
      Eigen::Vector3d ddx, ddy;
      RayDerivatives(rays, w, h, x, int(y), &ddx, &ddy);
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      for (double oy : kOffsets)
        for (double ox : kOffsets) {
          const Eigen::Vector3d rs = r + ox * ddx + oy * ddy;
          double u, v, ux, vx, uy, vy;
          if (!hit(rs, &u, &v) || u < -2 || v < -2 || u > cols + 1 || v > rows + 1) {
            sum += backdrop;
            continue;
          }
          double albedo = kLight;
          if (!front) {
            albedo = kBack;
          } else if (u >= -1 && v >= -1 && u <= cols && v <= rows) {
            // Footprint of a half-pixel sample in squares, for the box filter.
            double hu = 0, hv = 0;
            if (hit(rs + 0.5 * ddx, &ux, &vx) && hit(rs + 0.5 * ddy, &uy, &vy)) {
              hu = 0.5 * (std::abs(ux - u) + std::abs(uy - u));
              hv = 0.5 * (std::abs(vx - v) + std::abs(vy - v));
            }
            const double c = FilteredSquareWave(u, 2 * hu) * FilteredSquareWave(v, 2 * hv);
            albedo = (kLight + kDark) / 2 - (kLight - kDark) / 2 * c;
          }
          const Eigen::Vector3d p = acq_from_target * Eigen::Vector3d(u * s, v * s, 0);
          Eigen::Vector3f e = Eigen::Vector3f::Zero();
          for (const LampLight& l : lamps) {
            const Eigen::Vector3d to = l.position - p;
            const double d2 = to.squaredNorm();
            const double cos = n_acq.dot(to) / std::sqrt(d2);
            if (cos > 0) e += l.intensity * float(cos / d2);
          }
          sum += e * float(albedo / std::numbers::pi);
        }
      for (int k = 0; k < 3; ++k) img.at(x, int(y), k) = sum[k] / 4;
    }
  });
  Blur(&img, psf_px);
  return img;
}

bool SpecularNormal(const Eigen::Vector3d& centre, double radius, const Eigen::Vector3d& viewer,
                    const Eigen::Vector3d& light, Eigen::Vector3d* normal) {
  const Eigen::Vector3d uo = (viewer - centre).normalized(), ul = (light - centre).normalized();
  if (uo.dot(ul) < -0.995) return false;
  Eigen::Vector3d n = (uo + ul).normalized();
  // Fixed point: the normal at P = c + R n bisects the directions from P; a contraction with
  // ratio about R / distance, so a few dozen steps reach machine precision.
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector3d p = centre + radius * n;
    const Eigen::Vector3d next =
        ((viewer - p).normalized() + (light - p).normalized()).normalized();
    const double change = (next - n).norm();
    n = next;
    if (change < 1e-15) break;
  }
  if (!n.allFinite()) return false;
  *normal = n;
  return true;
}

Image RenderMirrorSphere(const CameraIntrinsics& camera, const Rigid3d& cam_from_frame,
                         const Eigen::Vector3d& centre, double radius,
                         const std::vector<LampLight>& lamps, double lamp_radius_m,
                         double room_radiance, const Eigen::Vector3f& backdrop, double psf_px) {
  const int w = camera.width, h = camera.height;
  Image img(w, h, 3);
  const auto rays_ptr = PixelRays(camera);
  const std::vector<Eigen::Vector3d>& rays = *rays_ptr;
  const Eigen::Vector3d c_cam = cam_from_frame * centre;
  const double dist = c_cam.norm();
  if (!(dist > radius)) throw RuntimeError("the simulated camera is inside the mirror sphere");
  const Eigen::Vector3d c_dir = c_cam / dist;
  const double alpha = std::asin(radius / dist);
  const Eigen::Vector3f mirror = Eigen::Vector3f::Constant(kMirrorReflectance * room_radiance);
  ParallelFor(h, [&](int64_t y) {
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector3d& r = rays[size_t(y) * w + x];
      Eigen::Vector3d ddx, ddy;
      RayDerivatives(rays, w, h, x, int(y), &ddx, &ddy);
      const double per_px = std::max(1e-12, 0.5 * (ddx.norm() + ddy.norm()));
      const double angle = std::acos(std::clamp(r.dot(c_dir), -1.0, 1.0));
      const float cover = float(std::clamp(0.5 + (alpha - angle) / per_px, 0.0, 1.0));
      const Eigen::Vector3f v = cover * mirror + (1 - cover) * backdrop;
      for (int k = 0; k < 3; ++k) img.at(x, int(y), k) = v[k];
    }
  });
  // The lens blurs before the pixels integrate: the rim is blurred here, each highlight is
  // splatted below as the blurred disc integrated over each pixel (blurring after binning would
  // keep the binned spot's pull towards the pixel centre).
  Blur(&img, psf_px);
  const Eigen::Vector3d viewer = cam_from_frame.Inverse().translation;
  for (const LampLight& l : lamps) {
    Eigen::Vector3d n;
    if (!SpecularNormal(centre, radius, viewer, l.position, &n)) continue;
    const Eigen::Vector3d p = centre + radius * n;
    Eigen::Vector2d uv;
    if (!camera.Project(cam_from_frame * p, &uv)) continue;
    const double dl = (l.position - p).norm(), dc = (viewer - p).norm();
    const double energy =
        kMirrorReflectance * radius * radius * camera.fx() * camera.fy() / (4 * dl * dl * dc * dc);
    const double disc_px = radius * lamp_radius_m / (2 * dl * dc) * camera.fx();
    const double sigma = std::sqrt(std::pow(std::max(0.1, disc_px / 2), 2) + psf_px * psf_px);
    const int x0 = int(std::floor(uv.x() - 4 * sigma)), x1 = int(std::ceil(uv.x() + 4 * sigma));
    const int y0 = int(std::floor(uv.y() - 4 * sigma)), y1 = int(std::ceil(uv.y() + 4 * sigma));
    // Each pixel gets the Gaussian's integral over its square (erf differences), so the
    // highlight's centroid is the specular point's projection exactly.
    auto weight = [&](int i, double mu) {
      const double k = 1 / (sigma * std::sqrt(2.0));
      return 0.5 * (std::erf((i + 0.5 - mu) * k) - std::erf((i - 0.5 - mu) * k));
    };
    for (int yy = std::max(0, y0); yy <= std::min(h - 1, y1); ++yy)
      for (int xx = std::max(0, x0); xx <= std::min(w - 1, x1); ++xx) {
        const auto wgt = float(energy * weight(xx, uv.x()) * weight(yy, uv.y()));
        for (int k = 0; k < 3; ++k) img.at(xx, yy, k) += wgt * l.intensity[k];
      }
  }
  return img;
}

}  // namespace srf::sim
