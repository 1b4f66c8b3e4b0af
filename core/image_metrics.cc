#include "core/image_metrics.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace srf {

std::vector<uint8_t> ObjectMask(const Image& alpha, float min_alpha) {
  std::vector<uint8_t> m(alpha.pixels());
  for (size_t i = 0; i < m.size(); ++i) m[i] = alpha.data[i] >= min_alpha;
  return m;
}

double ObjectPsnr(const Image& test, const Image& truth, const std::vector<uint8_t>& mask,
                  double peak_override) {
  double se = 0, peak = 0;
  int64_t n = 0;
  for (size_t i = 0; i < mask.size(); ++i) {
    if (!mask[i]) continue;
    for (int c = 0; c < 3; ++c) {
      const double d = double(test.data[3 * i + c]) - truth.data[3 * i + c];
      se += d * d;
      peak = std::max(peak, double(truth.data[3 * i + c]));
      ++n;
    }
  }
  if (peak_override > 0) peak = peak_override;
  if (n == 0 || peak <= 0) return 0;
  if (se == 0) return 200;
  return 10 * std::log10(peak * peak / (se / double(n)));
}

double MaskPeak(const Image& truth, const std::vector<uint8_t>& mask) {
  double peak = 0;
  for (size_t i = 0; i < mask.size(); ++i)
    if (mask[i])
      for (int c = 0; c < 3; ++c) peak = std::max(peak, double(truth.data[3 * i + c]));
  return peak;
}

double ObjectSsim(const Image& test, const Image& truth, const std::vector<uint8_t>& mask) {
  double peak = 0;
  for (size_t i = 0; i < mask.size(); ++i)
    if (mask[i])
      for (int c = 0; c < 3; ++c) peak = std::max(peak, double(truth.data[3 * i + c]));
  if (peak <= 0) return 0;
  const double c1 = 1e-4, c2 = 9e-4;
  double sum = 0;
  int64_t n = 0;
  for (int c = 0; c < 3; ++c) {
    cv::Mat x(truth.height, truth.width, CV_64F), y(truth.height, truth.width, CV_64F);
    for (int r = 0; r < truth.height; ++r)
      for (int q = 0; q < truth.width; ++q) {
        x.at<double>(r, q) = test.at(q, r, c) / peak;
        y.at<double>(r, q) = truth.at(q, r, c) / peak;
      }
    cv::Mat mx, my, sxx, syy, sxy;
    const cv::Size win(11, 11);
    cv::GaussianBlur(x, mx, win, 1.5);
    cv::GaussianBlur(y, my, win, 1.5);
    cv::GaussianBlur(x.mul(x), sxx, win, 1.5);
    cv::GaussianBlur(y.mul(y), syy, win, 1.5);
    cv::GaussianBlur(x.mul(y), sxy, win, 1.5);
    for (int r = 0; r < truth.height; ++r)
      for (int q = 0; q < truth.width; ++q) {
        if (!mask[size_t(r) * truth.width + q]) continue;
        const double ux = mx.at<double>(r, q), uy = my.at<double>(r, q);
        const double vx = sxx.at<double>(r, q) - ux * ux, vy = syy.at<double>(r, q) - uy * uy;
        const double cxy = sxy.at<double>(r, q) - ux * uy;
        sum += (2 * ux * uy + c1) * (2 * cxy + c2) / ((ux * ux + uy * uy + c1) * (vx + vy + c2));
        ++n;
      }
  }
  return n > 0 ? sum / double(n) : 0;
}

}  // namespace srf
