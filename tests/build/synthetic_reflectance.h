#pragma once
// Test fixture: the reflectance images of an analytic object, a textured sphere with a Lambert
// and a Blinn-Phong term (HDR highlights up to ~20x the diffuse level), seen by an orthographic
// camera along +z under L directional lamps on the upper hemisphere. The mask is the sphere's
// disc. Different views rotate the lamp set about the viewing axis, so highlights move.

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "core/image.h"

namespace srf::build::testing {

struct SyntheticView {
  std::vector<Image> lamps;
  cv::Mat mask;
};

inline SyntheticView MakeSphereView(int width, int height, int num_lamps, int view,
                                    double specular = 20, double shininess = 40) {
  SyntheticView s;
  s.mask = cv::Mat(height, width, CV_8UC1, cv::Scalar(0));
  const double cx = 0.5 * width, cy = 0.5 * height, radius = 0.42 * std::min(width, height);
  std::vector<double> lx(num_lamps), ly(num_lamps), lz(num_lamps);
  for (int j = 0; j < num_lamps; ++j) {
    // A spiral over the hemisphere z >= 0.15, rotated per view.
    const double t = (j + 0.5) / num_lamps;
    const double z = 0.15 + 0.85 * t, r = std::sqrt(1 - z * z);
    const double az = j * 2.399963 + 0.7 * view;  // golden angle
    lx[j] = r * std::cos(az);
    ly[j] = r * std::sin(az);
    lz[j] = z;
  }
  s.lamps.assign(num_lamps, Image(width, height, 3));
  const double tint[3] = {1.0, 0.8, 0.6};
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const double dx = (x + 0.5 - cx) / radius, dy = (cy - y - 0.5) / radius;
      const double rr = dx * dx + dy * dy;
      if (rr >= 1) continue;
      s.mask.at<uint8_t>(y, x) = 255;
      const double nx = dx, ny = dy, nz = std::sqrt(1 - rr);
      const double tex = 0.5 + 0.5 * std::sin(0.31 * x) * std::cos(0.23 * y);
      for (int j = 0; j < num_lamps; ++j) {
        const double ndl = std::max(0.0, nx * lx[j] + ny * ly[j] + nz * lz[j]);
        double hx = lx[j], hy = ly[j], hz = lz[j] + 1;
        const double hn = std::sqrt(hx * hx + hy * hy + hz * hz);
        const double ndh = std::max(0.0, (nx * hx + ny * hy + nz * hz) / hn);
        const double spec = ndl > 0 ? specular * std::pow(ndh, shininess) : 0;
        for (int c = 0; c < 3; ++c)
          s.lamps[j].at(x, y, c) = float(ndl * (0.15 + 0.7 * tex) * tint[c] + spec);
      }
    }
  return s;
}

}  // namespace srf::build::testing
