#include "sim/material.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace srf::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

double Fract(double x) { return x - std::floor(x); }

Eigen::Vector3f Mix(const Eigen::Vector3f& a, const Eigen::Vector3f& b, float t) {
  return a + (b - a) * t;
}

// Bilinear lookup with wrap-around in both directions; u, v in [0, 1).
Eigen::Vector3f SampleWrapped(const cv::Mat& img, double u, double v) {
  const double x = Fract(u) * img.cols - 0.5, y = Fract(v) * img.rows - 0.5;
  const int x0 = int(std::floor(x)), y0 = int(std::floor(y));
  const float fx = float(x - x0), fy = float(y - y0);
  auto at = [&](int xi, int yi) {
    xi = ((xi % img.cols) + img.cols) % img.cols;
    yi = ((yi % img.rows) + img.rows) % img.rows;
    const cv::Vec3f& p = img.at<cv::Vec3f>(yi, xi);
    return Eigen::Vector3f(p[0], p[1], p[2]);
  };
  return Mix(Mix(at(x0, y0), at(x0 + 1, y0), fx), Mix(at(x0, y0 + 1), at(x0 + 1, y0 + 1), fx), fy);
}

}  // namespace

Eigen::Vector3f Texture::Eval(const Eigen::Vector3d& p) const {
  switch (kind) {
    case TextureKind::kConstant:
      return a;
    case TextureKind::kChecker: {
      // A solid (3D) checker: parity of the cell index sum.
      const long s = long(std::floor(p.x() / scale_m)) + long(std::floor(p.y() / scale_m)) +
                     long(std::floor(p.z() / scale_m));
      return (s & 1) ? b : a;
    }
    case TextureKind::kStripes: {
      // Woven look: stripes along z, modulated by finer stripes around the axis.
      const double phi = std::atan2(p.y(), p.x());
      const double r = std::hypot(p.x(), p.y());
      const double w = 0.5 + 0.5 * std::sin(2 * kPi * p.z() / scale_m);
      const double c = 0.5 + 0.5 * std::sin(2 * kPi * phi * r / (0.5 * scale_m));
      return Mix(a, b, float(0.7 * w + 0.3 * c));
    }
    case TextureKind::kWood: {
      // Growth rings around the part's z axis, wobbled by the angle and height so they are not
      // perfect circles; a smooth ring profile avoids aliasing at the ring edge.
      const double r = std::hypot(p.x(), p.y());
      const double phi = std::atan2(p.y(), p.x());
      const double wobble =
          0.15 * scale_m * std::sin(3 * phi + 40 * p.z()) + 0.08 * scale_m * std::sin(7 * phi);
      const double t = Fract((r + wobble) / scale_m);
      const double ring = std::pow(0.5 + 0.5 * std::cos(2 * kPi * t), 3.0);
      return Mix(a, b, float(ring));
    }
    case TextureKind::kImage: {
      double u = 0, v = 0;
      switch (mapping) {
        case TextureMapping::kPlanar:
          u = p.x() / scale_m;
          v = p.y() / scale_m;
          break;
        case TextureMapping::kCylindrical:
          u = std::atan2(p.y(), p.x()) / (2 * kPi) + 0.5;
          v = p.z() / scale_m;
          break;
        case TextureMapping::kSpherical: {
          const double n = std::max(p.norm(), 1e-300);
          u = std::atan2(p.y(), p.x()) / (2 * kPi) + 0.5;
          v = std::acos(std::clamp(p.z() / n, -1.0, 1.0)) / kPi;
          break;
        }
      }
      return SampleWrapped(image, u, 1.0 - v);
    }
  }
  return a;
}

float Texture::MaxValue() const {
  switch (kind) {
    case TextureKind::kConstant:
      return a.maxCoeff();
    case TextureKind::kImage: {
      double mx = 0;
      cv::minMaxLoc(image.reshape(1), nullptr, &mx);
      return float(mx);
    }
    default:
      return std::max(a.maxCoeff(), b.maxCoeff());
  }
}

std::string Material::Check() const {
  const float d = diffuse.MaxValue();
  if (diffuse.a.minCoeff() < 0 || diffuse.b.minCoeff() < 0)
    return "albedo colours must be non-negative";
  if (ks.minCoeff() < 0) return "ks must be non-negative";
  if (dielectric()) {
    if (!(ior >= 1.0 && ior <= 4.0)) return "ior must be in [1, 4]";
    if (!(absorption_per_m.minCoeff() >= 0) || !absorption_per_m.allFinite())
      return "absorption_per_m must be finite and non-negative";
    return {};
  }
  if (!(transmission.minCoeff() >= 0) || !transmission.allFinite())
    return "transmission must be finite and non-negative";
  const float s = lobe == LobeModel::kNone ? 0.f : ks.maxCoeff();
  const float t = transmission.maxCoeff();
  if (d + s + t > 1.0f + 1e-6f)
    return fmt::format(
        "not energy conserving: max albedo {:.3f} + ks {:.3f} + transmission {:.3f} > 1", d, s, t);
  if (lobe == LobeModel::kBlinnPhong && !(exponent >= 1 && exponent <= 1e5))
    return "exponent must be in [1, 100000]";
  if (lobe == LobeModel::kWard &&
      !(alpha_x >= 0.01 && alpha_x <= 0.5 && alpha_y >= 0.01 && alpha_y <= 0.5))
    return "Ward alpha_x and alpha_y must be in [0.01, 0.5]";
  return {};
}

Eigen::Vector3f EvalBrdf(const Material& m, const Eigen::Vector3f& rho_d, const Eigen::Vector3d& wi,
                         const Eigen::Vector3d& wo) {
  const double ci = wi.z(), co = wo.z();
  if (m.dielectric()) return Eigen::Vector3f::Zero();
  if (ci < 0 && co > 0 && m.translucent()) return m.transmission * float(1.0 / kPi);
  if (ci <= 0 || co <= 0) return Eigen::Vector3f::Zero();
  Eigen::Vector3f f = rho_d * float(1.0 / kPi);
  if (m.lobe == LobeModel::kNone) return f;
  const Eigen::Vector3d h = (wi + wo).normalized();
  double lobe = 0;
  if (m.lobe == LobeModel::kBlinnPhong) {
    const double e = m.exponent;
    lobe =
        (e + 2) * (e + 4) / (8 * kPi * (std::exp2(-e / 2) + e)) * std::pow(std::max(h.z(), 0.0), e);
  } else {
    const double hx = h.x() / m.alpha_x, hy = h.y() / m.alpha_y;
    lobe = std::exp(-(hx * hx + hy * hy) / (h.z() * h.z())) /
           (4 * kPi * m.alpha_x * m.alpha_y * std::sqrt(ci * co));
  }
  return f + m.ks * float(lobe);
}

double FresnelDielectric(double cos_i, double n1, double n2, double* cos_t) {
  const double eta = n1 / n2;
  const double sin2_t = eta * eta * std::max(0.0, 1 - cos_i * cos_i);
  if (sin2_t >= 1) {
    if (cos_t) *cos_t = 0;
    return 1;
  }
  const double ct = std::sqrt(1 - sin2_t);
  if (cos_t) *cos_t = ct;
  const double rs = (n1 * cos_i - n2 * ct) / (n1 * cos_i + n2 * ct);
  const double rp = (n2 * cos_i - n1 * ct) / (n2 * cos_i + n1 * ct);
  return 0.5 * (rs * rs + rp * rp);
}

cv::Mat LoadTextureImage(const std::string& file, const std::string& where) {
  cv::Mat raw = cv::imread(file, cv::IMREAD_UNCHANGED);
  if (raw.empty())
    throw InputError(file, where, "cannot read the texture image (PNG, JPEG, EXR, ...)");
  if (raw.channels() == 1) cv::cvtColor(raw, raw, cv::COLOR_GRAY2BGR);
  if (raw.channels() == 4) cv::cvtColor(raw, raw, cv::COLOR_BGRA2BGR);
  cv::Mat rgb;
  cv::cvtColor(raw, rgb, cv::COLOR_BGR2RGB);
  cv::Mat f;
  if (rgb.depth() == CV_8U) {
    rgb.convertTo(f, CV_32FC3, 1.0 / 255);
    // sRGB to linear (IEC 61966-2-1).
    f.forEach<cv::Vec3f>([](cv::Vec3f& p, const int*) {
      for (int c = 0; c < 3; ++c)
        p[c] = p[c] <= 0.04045f ? p[c] / 12.92f : std::pow((p[c] + 0.055f) / 1.055f, 2.4f);
    });
  } else if (rgb.depth() == CV_16U) {
    rgb.convertTo(f, CV_32FC3, 1.0 / 65535);
  } else {
    rgb.convertTo(f, CV_32FC3);
  }
  return f;
}

}  // namespace srf::sim
