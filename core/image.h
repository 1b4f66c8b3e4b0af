#pragma once
// Images: linear HDR float images in OpenEXR, integer images (raw brackets, masks, previews) in
// PNG. Readers check everything they are given: a truncated, corrupt or hostile file is an
// InputError naming the file, never a crash or an unbounded allocation.

#include <map>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "core/fs.h"

namespace srf {

// A float image, channels interleaved per pixel (RGB or single channel Y), row-major, linear.
struct Image {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<float> data;
  // Free-form string attributes stored in the EXR header (exposure, device, view ...).
  std::map<std::string, std::string> metadata;

  Image() = default;
  Image(int w, int h, int c) : width(w), height(h), channels(c), data(size_t(w) * h * c, 0.f) {}
  float& at(int x, int y, int c) { return data[(size_t(y) * width + x) * channels + c]; }
  float at(int x, int y, int c) const { return data[(size_t(y) * width + x) * channels + c]; }
  size_t pixels() const { return size_t(width) * height; }
};

enum class ExrPixelType { kHalf, kFloat };

// Largest image a reader accepts, in samples (width x height x channels): 2^30.
inline constexpr size_t kMaxImageSamples = size_t(1) << 30;

// OpenEXR's lossless compressions the project writes. ZIP gives the smaller files on smooth,
// noise-free images (the simulator's truth, frames, visibility maps); PIZ on captured images,
// whose sensor noise defeats ZIP's predictor: on the doll's captured 1360x1032 HDR images it is
// 1.91x against ZIP's 1.89x, and encodes in 43 ms against 109 ms on one thread
// (bench/exr_bench.cc).
enum class ExrCompression { kZip, kPiz };

// Writes a 1-channel (Y) or 3-channel (R, G, B) image atomically (core/fs.h). Half floats by
// default (an 11-bit significand: 0.05% relative rounding); values beyond half's range (65504) are
// clamped by OpenEXR.
void WriteExr(const fs::path& path, const Image& image, ExrPixelType type = ExrPixelType::kHalf,
              ExrCompression compression = ExrCompression::kZip);
// Reads Y, or R, G, B (any other channel set is an InputError), as float.
Image ReadExr(const fs::path& path);

// Writes an 8- or 16-bit, 1- or 3-channel cv::Mat (BGR order, as OpenCV keeps it) atomically.
// With a non-empty sidecar, also writes <path>.json holding it (exposure, gain, timestamp ...).
void WritePng(const fs::path& path, const cv::Mat& image, const std::string& sidecar_json = {});
// Writes an 8-bit, 1- or 3-channel cv::Mat as a baseline JPEG (libjpeg through OpenCV) atomically.
void WriteJpeg(const fs::path& path, const cv::Mat& image, int quality = 95);
// Reads an 8- or 16-bit PNG unchanged (CV_8U or CV_16U, 1 or 3 channels).
cv::Mat ReadPng(const fs::path& path);

}  // namespace srf

namespace srf {
// Tone maps a linear image for viewing: scale by 2^exposure_stops, clamp, sRGB-encode, 8-bit BGR
// (or gray for one channel).
cv::Mat TonemapToSrgb8(const Image& image, double exposure_stops = 0.0);
}  // namespace srf
