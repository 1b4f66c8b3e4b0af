#include "build/silhouette.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "core/error.h"

namespace srf::build {

std::string SilhouetteOptions::Check() const {
  if (!(sil_brighter >= 0) || !std::isfinite(sil_brighter)) return "sil_brighter must be >= 0";
  if (!(sil_floor >= 0) || !std::isfinite(sil_floor)) return "sil_floor must be >= 0";
  if (!(sil_chroma > 0) || !std::isfinite(sil_chroma)) return "sil_chroma must be > 0";
  if (!(sil_dark >= 0 && sil_dark < 1)) return "sil_dark must be in [0, 1)";
  if (sil_close < 0 || sil_close > 16) return "sil_close must be in 0..16";
  if (sil_min_area < 0) return "sil_min_area must be >= 0";
  if (!(sil_keep >= 0 && sil_keep <= 1)) return "sil_keep must be in [0, 1]";
  if (!(sil_backlit > 0 && sil_backlit < 1)) return "sil_backlit must be in (0, 1)";
  return "";
}

SilhouetteBuilder::SilhouetteBuilder(const Image& background, const SilhouetteOptions& options)
    : background_(background), options_(options) {
  CHECK(background.channels == 3);
  raw_ = cv::Mat::zeros(background.height, background.width, CV_8UC1);
  sum_ = Image(background.width, background.height, 3);
  max_y_.assign(background.pixels(), 0.f);
}

void SilhouetteBuilder::AddLamp(const Image& image, const std::string& file) {
  if (image.width != background_.width || image.height != background_.height || image.channels != 3)
    throw InputError(file, "size",
                     fmt::format("an RGB image of the background plate's size {}x{}, got {}x{}x{}",
                                 background_.width, background_.height, image.width, image.height,
                                 image.channels));
  const float brighter = float(1 + options_.sil_brighter), floor = float(options_.sil_floor);
  const float chroma = float(options_.sil_chroma);
  const size_t n = image.pixels();
  for (size_t i = 0; i < n; ++i) {
    const float* p = &image.data[3 * i];
    const float* b = &background_.data[3 * i];
    float* s = &sum_.data[3 * i];
    s[0] += p[0], s[1] += p[1], s[2] += p[2];
    const float sp = p[0] + p[1] + p[2], sb = b[0] + b[1] + b[2];
    const float yp = sp / 3, yb = sb / 3;
    if (!std::isfinite(yp)) continue;
    max_y_[i] = std::max(max_y_[i], yp);
    uint8_t& out = raw_.data[i];
    if (out) continue;
    if (yp > brighter * yb + floor) {
      out = 255;
      continue;
    }
    if (yp > 0.25f * yb + floor && sb > 0) {
      const float d = std::abs(p[0] / sp - b[0] / sb) + std::abs(p[1] / sp - b[1] / sb) +
                      std::abs(p[2] / sp - b[2] / sb);
      if (d > chroma) out = 255;
    }
  }
  ++lamps_;
}

void SilhouetteBuilder::AddBacklit(const Image& object, const Image& plate,
                                   const std::string& file) {
  for (const Image* im : {&object, &plate})
    if (im->width != background_.width || im->height != background_.height || im->channels != 3)
      throw InputError(
          file, "size",
          fmt::format("an RGB image of the background plate's size {}x{}, got "
                      "{}x{}x{}",
                      background_.width, background_.height, im->width, im->height, im->channels));
  const float rel = float(options_.sil_backlit), floor = float(options_.sil_floor);
  for (size_t i = 0; i < object.pixels(); ++i) {
    const float* o = &object.data[3 * i];
    const float* p = &plate.data[3 * i];
    const float yo = (o[0] + o[1] + o[2]) / 3, yp = (p[0] + p[1] + p[2]) / 3;
    if (std::isfinite(yo) && yp > floor && std::abs(yo - yp) > rel * yp) raw_.data[i] = 255;
  }
}

cv::Mat SilhouetteBuilder::Raw() const {
  cv::Mat raw = raw_.clone();
  const float dark = float(options_.sil_dark), floor = float(options_.sil_floor);
  for (size_t i = 0; i < background_.pixels(); ++i) {
    const float* b = &background_.data[3 * i];
    const float yb = (b[0] + b[1] + b[2]) / 3;
    if (lamps_ > 0 && yb > floor && max_y_[i] < dark * yb) raw.data[i] = 255;
  }
  return raw;
}

cv::Mat SilhouetteBuilder::Finish() const { return CleanMask(Raw(), options_); }

cv::Mat SilhouetteBuilder::Preview(int max_side) const {
  Image mean = sum_;
  if (lamps_ > 0)
    for (float& v : mean.data) v /= float(lamps_);
  // Expose so that the 99th percentile of the mean's luminance inside the mask maps to 0.8.
  std::vector<float> lum;
  for (size_t i = 0; i < mean.pixels(); ++i)
    if (raw_.data[i])
      lum.push_back((mean.data[3 * i] + mean.data[3 * i + 1] + mean.data[3 * i + 2]) / 3);
  double stops = 0;
  if (!lum.empty()) {
    const size_t k = size_t(0.99 * double(lum.size() - 1));
    std::nth_element(lum.begin(), lum.begin() + k, lum.end());
    if (lum[k] > 0) stops = std::log2(0.8 / lum[k]);
  }
  cv::Mat bgr = TonemapToSrgb8(mean, stops);
  const double scale = std::min(1.0, double(max_side) / std::max(bgr.cols, bgr.rows));
  if (scale < 1) {
    cv::Mat small;
    cv::resize(bgr, small, cv::Size(), scale, scale, cv::INTER_AREA);
    return small;
  }
  return bgr;
}

cv::Mat CleanMask(const cv::Mat& raw, const SilhouetteOptions& options) {
  CHECK(raw.type() == CV_8UC1);
  cv::Mat m = raw.clone();
  if (options.sil_close > 0) {
    const int k = 2 * options.sil_close + 1;
    cv::morphologyEx(m, m, cv::MORPH_CLOSE,
                     cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(k, k)),
                     cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  }
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(m, labels, stats, centroids, 8, CV_32S);
  int largest = 0;
  for (int i = 1; i < n; ++i) largest = std::max(largest, stats.at<int>(i, cv::CC_STAT_AREA));
  std::vector<uint8_t> keep(size_t(std::max(n, 1)), 0);
  for (int i = 1; i < n; ++i) {
    const int area = stats.at<int>(i, cv::CC_STAT_AREA);
    keep[i] = area >= options.sil_min_area && area >= options.sil_keep * largest;
  }
  cv::Mat out = cv::Mat::zeros(m.size(), CV_8UC1);
  for (int y = 0; y < m.rows; ++y) {
    const int* l = labels.ptr<int>(y);
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int x = 0; x < m.cols; ++x) o[x] = keep[l[x]] ? 255 : 0;
  }
  return out;
}

namespace {

// The factor that keeps a sheet of rows x columns cells of tw x th pixels within 4096 a side.
double SheetScale(double tw, double th, int columns, int rows) {
  return std::min({1.0, 4096.0 / (tw * columns), 4096.0 / (th * rows)});
}

}  // namespace

int ContactSheetPreviewSide(int views, int columns, int width, int height, int max_side) {
  CHECK(views >= 1 && columns >= 1 && width >= 1 && height >= 1 && max_side >= 1);
  const int rows = (views + columns - 1) / columns;
  const double s = double(max_side) / std::max(width, height);  // Preview(max_side)'s scale
  const double tw = std::max(1.0, std::floor(width * s)),
               th = std::max(1.0, std::floor(height * s));
  return std::max(1, int(std::ceil(max_side * SheetScale(tw, th, columns, rows))));
}

cv::Mat ContactSheet(const std::vector<cv::Mat>& previews, const std::vector<cv::Mat>& masks,
                     int columns) {
  CHECK(previews.size() == masks.size());
  CHECK(columns >= 1);
  if (masks.empty()) return cv::Mat::zeros(1, 1, CV_8UC3);
  const int rows = (int(masks.size()) + columns - 1) / columns;
  int tw = 0, th = 0;
  for (const cv::Mat& m : masks) tw = std::max(tw, m.cols), th = std::max(th, m.rows);
  const double scale = SheetScale(tw, th, columns, rows);
  tw = std::max(1, int(tw * scale)), th = std::max(1, int(th * scale));
  cv::Mat sheet(rows * (th + 1) + 1, columns * (tw + 1) + 1, CV_8UC3, cv::Scalar(40, 40, 40));
  for (size_t i = 0; i < masks.size(); ++i) {
    cv::Mat p, m;
    cv::resize(previews[i].empty() ? cv::Mat(masks[i].size(), CV_8UC3, cv::Scalar(128, 128, 128))
                                   : previews[i],
               p, cv::Size(tw, th), 0, 0, cv::INTER_AREA);
    cv::resize(masks[i], m, cv::Size(tw, th), 0, 0, cv::INTER_NEAREST);
    cv::Mat edge;
    cv::morphologyEx(m, edge, cv::MORPH_GRADIENT, cv::Mat::ones(3, 3, CV_8U));
    for (int y = 0; y < th; ++y)
      for (int x = 0; x < tw; ++x) {
        cv::Vec3b& c = p.at<cv::Vec3b>(y, x);
        if (edge.at<uint8_t>(y, x))
          c = cv::Vec3b(0, 0, 255);
        else if (!m.at<uint8_t>(y, x))
          c = cv::Vec3b(c[0] / 4, c[1] / 4, c[2] / 4);
      }
    const int r = int(i) / columns, col = int(i) % columns;
    p.copyTo(sheet(cv::Rect(1 + col * (tw + 1), 1 + r * (th + 1), tw, th)));
  }
  return sheet;
}

}  // namespace srf::build
