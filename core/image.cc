#include "core/image.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <Imath/half.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfStringAttribute.h>
#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "core/error.h"

namespace srf {
namespace {

const char* const kRgb[3] = {"R", "G", "B"};

std::vector<std::string> ChannelNames(int channels) {
  if (channels == 1) return {"Y"};
  if (channels == 3) return {"R", "G", "B"};
  return {};
}

}  // namespace

void WriteExr(const fs::path& path, const Image& image, ExrPixelType type) {
  const auto names = ChannelNames(image.channels);
  if (names.empty() || image.width <= 0 || image.height <= 0 ||
      image.data.size() != image.pixels() * image.channels)
    throw RuntimeError(fmt::format("{}: cannot write an image of {}x{}x{} with {} samples as EXR",
                                   path.string(), image.width, image.height, image.channels,
                                   image.data.size()));
  AtomicOutput out(path);
  try {
    Imf::Header header(image.width, image.height);
    header.compression() = Imf::ZIP_COMPRESSION;
    const Imf::PixelType pt = type == ExrPixelType::kHalf ? Imf::HALF : Imf::FLOAT;
    for (const auto& n : names) header.channels().insert(n, Imf::Channel(pt));
    for (const auto& [k, v] : image.metadata) header.insert(k, Imf::StringAttribute(v));
    // The frame buffer's type must match the file's: convert to half first when writing half.
    Imf::FrameBuffer fb;
    std::vector<half> halves;
    char* base = const_cast<char*>(reinterpret_cast<const char*>(image.data.data()));
    size_t elem = sizeof(float);
    if (pt == Imf::HALF) {
      halves.resize(image.data.size());
      for (size_t i = 0; i < halves.size(); ++i) halves[i] = half(image.data[i]);
      base = reinterpret_cast<char*>(halves.data());
      elem = sizeof(half);
    }
    const size_t xs = elem * image.channels;
    for (int c = 0; c < image.channels; ++c)
      fb.insert(names[c], Imf::Slice(pt, base + c * elem, xs, xs * image.width));
    Imf::OutputFile file(out.temp_path().c_str(), header);
    file.setFrameBuffer(fb);
    file.writePixels(image.height);
  } catch (const std::exception& e) {
    throw RuntimeError(fmt::format("{}: writing EXR failed: {}", path.string(), e.what()));
  }
  out.Commit();
}

Image ReadExr(const fs::path& path) {
  const std::string where = path.string();
  if (!fs::exists(path)) throw InputError(where, "", "file not found");
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i dw = file.header().dataWindow();
    const int64_t w = int64_t(dw.max.x) - dw.min.x + 1;
    const int64_t h = int64_t(dw.max.y) - dw.min.y + 1;
    const Imf::ChannelList& cl = file.header().channels();
    int channels = 0;
    if (cl.findChannel("R") && cl.findChannel("G") && cl.findChannel("B")) {
      channels = 3;
    } else if (cl.findChannel("Y")) {
      channels = 1;
    } else {
      throw InputError(where, "channels", "expected R, G, B or Y channels");
    }
    if (w <= 0 || h <= 0 || size_t(w) * size_t(h) * channels > kMaxImageSamples)
      throw InputError(where, "dataWindow",
                       fmt::format("expected a size up to 2^30 samples, got {}x{}", w, h));
    Image img(int(w), int(h), channels);
    Imf::FrameBuffer fb;
    const size_t xs = sizeof(float) * channels;
    // Slices are addressed relative to the data window's origin.
    char* base = reinterpret_cast<char*>(img.data.data()) -
                 (ptrdiff_t(dw.min.x) * ptrdiff_t(xs) + ptrdiff_t(dw.min.y) * ptrdiff_t(xs) * w);
    for (int c = 0; c < channels; ++c)
      fb.insert(channels == 1 ? "Y" : kRgb[c],
                Imf::Slice(Imf::FLOAT, base + c * sizeof(float), xs, xs * size_t(w)));
    file.setFrameBuffer(fb);
    if (!file.isComplete()) throw InputError(where, "", "the EXR file is incomplete (truncated?)");
    file.readPixels(dw.min.y, dw.max.y);
    for (auto it = file.header().begin(); it != file.header().end(); ++it) {
      if (const auto* s = dynamic_cast<const Imf::StringAttribute*>(&it.attribute()))
        img.metadata[it.name()] = s->value();
    }
    return img;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(where, "", fmt::format("not a readable OpenEXR file: {}", e.what()));
  }
}

void WritePng(const fs::path& path, const cv::Mat& image, const std::string& sidecar_json) {
  if (image.empty() || (image.depth() != CV_8U && image.depth() != CV_16U) ||
      (image.channels() != 1 && image.channels() != 3))
    throw RuntimeError(
        fmt::format("{}: PNG takes 8- or 16-bit images with 1 or 3 channels", path.string()));
  std::vector<uchar> bytes;
  if (!cv::imencode(".png", image, bytes))
    throw RuntimeError(fmt::format("{}: PNG encoding failed", path.string()));
  if (!sidecar_json.empty()) {
    fs::path side = path;
    side += ".json";
    WriteFileAtomic(side, sidecar_json);
  }
  WriteFileAtomic(path,
                  std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

cv::Mat ReadPng(const fs::path& path) {
  const std::string data = ReadFile(path);
  static const unsigned char kSig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (data.size() < 8 || std::memcmp(data.data(), kSig, 8) != 0)
    throw InputError(path.string(), "", "not a PNG file (bad signature)");
  // IHDR: width and height at bytes 16..23, checked before OpenCV allocates anything.
  if (data.size() < 33) throw InputError(path.string(), "IHDR", "truncated PNG header");
  auto be32 = [&](size_t o) {
    return (uint32_t(uint8_t(data[o])) << 24) | (uint32_t(uint8_t(data[o + 1])) << 16) |
           (uint32_t(uint8_t(data[o + 2])) << 8) | uint32_t(uint8_t(data[o + 3]));
  };
  const uint64_t w = be32(16), h = be32(20);
  if (w == 0 || h == 0 || w * h * 4 > kMaxImageSamples)
    throw InputError(path.string(), "IHDR", fmt::format("implausible size {}x{}", w, h));
  cv::Mat buf(1, int(data.size()), CV_8U, const_cast<char*>(data.data()));
  cv::Mat img;
  try {
    img = cv::imdecode(buf, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw InputError(path.string(), "", fmt::format("corrupt PNG: {}", e.what()));
  }
  if (img.empty()) throw InputError(path.string(), "", "corrupt or truncated PNG");
  if (img.channels() == 4) throw InputError(path.string(), "", "expected 1 or 3 channels, got 4");
  return img;
}

}  // namespace srf

namespace srf {
cv::Mat TonemapToSrgb8(const Image& image, double exposure_stops) {
  const float scale = float(std::exp2(exposure_stops));
  cv::Mat out(image.height, image.width, image.channels == 1 ? CV_8UC1 : CV_8UC3);
  auto encode = [scale](float v) {
    float x = std::clamp(v * scale, 0.f, 1.f);
    x = x <= 0.0031308f ? 12.92f * x : 1.055f * std::pow(x, 1.f / 2.4f) - 0.055f;
    return uchar(std::lround(x * 255.f));
  };
  for (int y = 0; y < image.height; ++y) {
    uchar* row = out.ptr<uchar>(y);
    for (int x = 0; x < image.width; ++x) {
      if (image.channels == 1) {
        row[x] = encode(image.at(x, y, 0));
      } else {
        for (int c = 0; c < 3; ++c) row[3 * x + c] = encode(image.at(x, y, 2 - c));
      }
    }
  }
  return out;
}
}  // namespace srf
