// srf image info FILE / srf image tonemap IN.exr OUT.png: look at the images a scan holds.

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "cli/command.h"
#include "core/error.h"
#include "core/file_extension.h"
#include "core/fs.h"
#include "core/image.h"

#include <opencv2/core.hpp>

namespace srf::cli {
namespace {

bool IsExr(const std::string& p) { return p.size() > 4 && p.compare(p.size() - 4, 4, ".exr") == 0; }

int ImageInfo(const std::string& path) {
  if (!IsExr(path)) {
    const cv::Mat m = ReadPng(path);
    double lo, hi;
    cv::minMaxLoc(m.reshape(1), &lo, &hi);
    fmt::print("{}: PNG {}x{}, {} channel(s), {}-bit, min {} max {}\n", path, m.cols, m.rows,
               m.channels(), m.depth() == CV_16U ? 16 : 8, lo, hi);
    return 0;
  }
  const Image img = ReadExr(path);
  double lo = std::numeric_limits<double>::infinity(), hi = -lo, sum = 0;
  size_t bad = 0;
  for (float v : img.data) {
    if (!std::isfinite(v)) {
      ++bad;
      continue;
    }
    lo = std::min<double>(lo, v);
    hi = std::max<double>(hi, v);
    sum += v;
  }
  fmt::print("{}: EXR {}x{}, {} channel(s), min {:.6g} max {:.6g} mean {:.6g}, {} non-finite\n",
             path, img.width, img.height, img.channels, lo, hi,
             sum / std::max<size_t>(1, img.data.size() - bad), bad);
  for (const auto& [k, v] : img.metadata) fmt::print("  {} = {}\n", k, v);
  return 0;
}

// OUT's format is its extension's: PNG or JPEG (sRGB, 8-bit), or EXR (linear, scaled by
// 2^stops, half float).
int ImageTonemap(const std::string& in, const std::string& out, double stops) {
  const std::string ext = LowerExtension(out);
  if (ext != ".png" && ext != ".jpg" && ext != ".jpeg" && ext != ".exr")
    throw InputError("<flags>", "OUT",
                     fmt::format("a file name ending in .png, .jpg, .jpeg or .exr (the formats "
                                 "tonemap writes), got \"{}\"",
                                 out));
  if (!IsExr(in)) throw InputError(in, "", "expected an OpenEXR (.exr) input");
  RequireParentFolder(out, "OUT");
  Image image = ReadExr(in);
  if (ext == ".exr") {
    const auto scale = float(std::exp2(stops));
    for (float& v : image.data) v *= scale;
    WriteExr(out, image);
  } else if (ext == ".png") {
    WritePng(out, TonemapToSrgb8(image, stops));
  } else {
    WriteJpeg(out, TonemapToSrgb8(image, stops));
  }
  return 0;
}

}  // namespace

std::vector<Registered> RegisterImage(CLI::App* parent) {
  CLI::App* image = parent->add_subcommand("image", "Inspect and convert EXR and PNG images");
  image->require_subcommand(1);
  CLI::App* info =
      image->add_subcommand("info", "Size, channels, value range and metadata of an image");
  auto path = std::make_shared<std::string>();
  info->add_option("FILE", *path, "EXR or PNG file")->required();
  CLI::App* tm = image->add_subcommand(
      "tonemap",
      "Linear EXR to an sRGB 8-bit PNG or JPEG for viewing, or to an EXR scaled by the "
      "exposure (the output's extension chooses)");
  auto in = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto stops = std::make_shared<double>(0.0);
  tm->add_option("IN", *in, "input EXR")->required();
  tm->add_option("OUT", *out, "output .png, .jpg/.jpeg or .exr (its folder must exist)")
      ->required();
  tm->add_option("--exposure", *stops, "exposure adjustment in stops (default 0)");
  return {{image, nullptr},
          {info, [path] { return ImageInfo(*path); }},
          {tm, [in, out, stops] { return ImageTonemap(*in, *out, *stops); }}};
}

}  // namespace srf::cli
