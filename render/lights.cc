#include "render/lights.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <fmt/format.h>
#include <Eigen/Geometry>

#include "core/check.h"
#include "core/error.h"

namespace srf::render {

std::string EnvironmentOptions::Check() const {
  if (rows < 1 || rows > 4096) return fmt::format("rows must be in 1..4096, got {}", rows);
  if (!(threshold >= 0 && threshold < 1))
    return fmt::format("threshold must be in [0, 1), got {}", threshold);
  return {};
}

EnvironmentSamples SampleEnvironment(const Image& map, const EnvironmentOptions& options,
                                     const std::string& file) {
  CHECK_MSG(options.Check().empty(), "{}", options.Check());
  if (map.channels != 3) throw InputError(file, "channels", "an RGB lat-long map");
  if (map.width != 2 * map.height)
    throw InputError(
        file, "size",
        fmt::format("a lat-long map with width = 2 × height, got {}×{}", map.width, map.height));
  if (map.height < options.rows)
    throw InputError(
        file, "size",
        fmt::format("at least {} rows (the environment's rows), got {}", options.rows, map.height));
  for (float x : map.data)
    if (!(std::isfinite(x) && x >= 0))
      throw InputError(file, "pixels", "finite, non-negative radiance");
  const int rows = options.rows, cols = 2 * rows;
  const double pi = std::numbers::pi;
  EnvironmentSamples out;
  out.cells = rows * cols;
  std::vector<Eigen::Vector3d> dirs, rgbs;
  std::vector<double> lum;
  double total = 0;
  for (int r = 0; r < rows; ++r) {
    const int y0 = int(int64_t(r) * map.height / rows),
              y1 = int(int64_t(r + 1) * map.height / rows);
    const double t0 = pi * r / rows, t1 = pi * (r + 1) / rows, tc = 0.5 * (t0 + t1);
    const double solid = (2 * pi / cols) * (std::cos(t0) - std::cos(t1));
    for (int c = 0; c < cols; ++c) {
      const int x0 = int(int64_t(c) * map.width / cols),
                x1 = int(int64_t(c + 1) * map.width / cols);
      // The cell's mean radiance, each pixel weighted by its own solid angle (sin θ).
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      double wsum = 0;
      for (int y = y0; y < y1; ++y) {
        const double w = std::sin(pi * (y + 0.5) / map.height);
        for (int x = x0; x < x1; ++x) {
          sum += w * Eigen::Vector3d(map.at(x, y, 0), map.at(x, y, 1), map.at(x, y, 2));
          wsum += w;
        }
      }
      const Eigen::Vector3d rgb = wsum > 0 ? Eigen::Vector3d(sum / wsum * solid) : sum;
      const double phi = 2 * pi * (c + 0.5) / cols;
      dirs.emplace_back(std::sin(tc) * std::cos(phi), std::sin(tc) * std::sin(phi), std::cos(tc));
      rgbs.push_back(rgb);
      lum.push_back(std::max(0.0, Luminance(rgb)));
      total += lum.back();
    }
  }
  double dropped = 0;
  for (size_t i = 0; i < dirs.size(); ++i) {
    if (total > 0 && lum[i] >= options.threshold * total && lum[i] > 0) {
      out.to_light.push_back(dirs[i]);
      out.rgb.push_back(rgbs[i]);
    } else {
      dropped += lum[i];
    }
  }
  out.dropped_fraction = total > 0 ? dropped / total : 0;
  return out;
}

LightKey AnimatedLight::At(double t) const {
  CHECK(!keys.empty());
  if (t <= keys.front().time_s) return keys.front();
  if (t >= keys.back().time_s) return keys.back();
  size_t i = 1;
  while (keys[i].time_s < t) ++i;
  const LightKey &a = keys[i - 1], &b = keys[i];
  const double s = (t - a.time_s) / (b.time_s - a.time_s);
  LightKey k;
  k.time_s = t;
  k.position_m = (1 - s) * a.position_m + s * b.position_m;
  const Eigen::Vector3d d = (1 - s) * a.direction + s * b.direction;
  k.direction = d.norm() > 1e-12 ? Eigen::Vector3d(d.normalized()) : a.direction;
  k.rotation_deg = (1 - s) * a.rotation_deg + s * b.rotation_deg;
  k.color = (1 - s) * a.color + s * b.color;
  k.intensity = (1 - s) * a.intensity + s * b.intensity;
  return k;
}

bool AnimatedLight::StillBetween(double a, double b) const {
  if (a > b) std::swap(a, b);
  if (keys.size() <= 1 || b <= keys.front().time_s || a >= keys.back().time_s) return true;
  const LightKey ka = At(a);
  // Still when every key inside [a, b] and both ends carry the same values.
  auto same = [&](const LightKey& k) {
    return k.position_m == ka.position_m && k.direction == ka.direction &&
           k.rotation_deg == ka.rotation_deg && k.color == ka.color && k.intensity == ka.intensity;
  };
  for (const LightKey& k : keys)
    if (k.time_s > a && k.time_s < b && !same(k)) return false;
  return same(At(b));
}

std::vector<LightSample> LightRig::At(double t) const {
  std::vector<LightSample> out;
  for (const AnimatedLight& light : lights) {
    const LightKey k = light.At(t);
    const Eigen::Vector3d rgb = k.color * k.intensity;
    if (rgb.isZero(0.0)) continue;
    switch (light.type) {
      case LightType::kPoint:
        out.push_back({true, k.position_m, rgb});
        break;
      case LightType::kDirectional:
        out.push_back({false, k.direction.normalized(), rgb});
        break;
      case LightType::kEnvironment: {
        CHECK(light.environment);
        const Eigen::Matrix3d turn =
            Eigen::AngleAxisd(k.rotation_deg * std::numbers::pi / 180, Eigen::Vector3d::UnitZ())
                .toRotationMatrix();
        const EnvironmentSamples& env = *light.environment;
        for (size_t i = 0; i < env.to_light.size(); ++i) {
          const Eigen::Vector3d c = env.rgb[i].cwiseProduct(rgb);
          if (!c.isZero(0.0)) out.push_back({false, turn * env.to_light[i], c});
        }
        break;
      }
    }
  }
  return out;
}

bool LightRig::StillBetween(double a, double b) const {
  for (const AnimatedLight& l : lights)
    if (!l.StillBetween(a, b)) return false;
  return true;
}

}  // namespace srf::render
