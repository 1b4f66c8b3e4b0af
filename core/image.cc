#include "core/image.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>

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

// Walks the header of an OpenEXR file before OpenEXR reads it, so that sizes a hostile file
// declares are checked against the file before any allocation: OpenEXR 3.1 allocates an
// attribute's declared size, a preview's declared pixels and the line offset table from the data
// window before it reads them. Accepts single-part scan-line images (what srfkit and most tools
// write); rejects tiled, deep and multi-part files.
void CheckExrHeader(const fs::path& path, const std::string& where) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(where, "", "cannot open the file");
  in.seekg(0, std::ios::end);
  const uint64_t size = uint64_t(in.tellg());
  in.seekg(0);
  constexpr uint64_t kMaxHeader = 1 << 20;
  // The header is read as far as the walk needs it, up to 1 MiB: a camera's header is a few
  // hundred bytes, and reading 1 MiB up front read most of a 1.2 MB image twice (once here, once
  // by OpenEXR).
  const uint64_t limit = std::min(size, kMaxHeader);
  std::string buf;
  auto have = [&](uint64_t end) {
    if (end <= buf.size()) return true;
    if (end > limit) return false;
    const uint64_t old = buf.size();
    const uint64_t want = std::min(limit, std::max({end, old * 2, uint64_t(16) << 10}));
    buf.resize(want);
    in.read(buf.data() + old, std::streamsize(want - old));
    buf.resize(old + uint64_t(std::max<std::streamsize>(in.gcount(), 0)));
    return end <= buf.size();
  };
  have(8);
  auto u32 = [&](uint64_t at) {
    uint32_t v;
    std::memcpy(&v, buf.data() + at, 4);
    return v;
  };
  if (size < 8 || u32(0) != 20000630u)
    throw InputError(where, "header", "expected an OpenEXR file (magic number 20000630)");
  const uint32_t version = u32(4);
  if ((version & 0xff) != 2) throw InputError(where, "header", "expected OpenEXR format version 2");
  if (version & 0x1800)
    throw InputError(where, "header", "expected a single-part flat image, not deep or multi-part");
  // Tiled files are refused: their offset tables depend on tile sizes and levels that OpenEXR
  // allocates before reading, and srfkit and the cameras write scan lines.
  if (version & 0x200)
    throw InputError(where, "header", "expected a scan-line image, not a tiled one");
  uint64_t pos = 8;
  auto token = [&](const char* what) {
    size_t end = buf.find('\0', pos);
    while (end == std::string::npos && have(buf.size() + 1)) end = buf.find('\0', pos);
    if (end == std::string::npos || end - pos > 255)
      throw InputError(where, "header",
                       fmt::format("{} at byte {} is not a terminated name within the header "
                                   "(truncated, or a header over 1 MiB)",
                                   what, pos));
    std::string t = buf.substr(pos, end - pos);
    pos = end + 1;
    return t;
  };
  int64_t height = -1, width = -1;
  uint64_t line_bytes = 0;  // bytes of one pixel over all channels
  int compression = 0;
  while (true) {
    const std::string name = token("attribute name");
    if (name.empty()) break;
    const std::string type = token("attribute type");
    if (!have(pos + 4)) throw InputError(where, name, "header ends inside the attribute");
    const auto bytes = int32_t(u32(pos));
    pos += 4;
    if (bytes < 0 || pos + uint64_t(bytes) > size)
      throw InputError(
          where, name,
          fmt::format("attribute of {} bytes runs past the end of the {}-byte file", bytes, size));
    if (!have(pos + uint64_t(bytes)))
      throw InputError(where, name, "expected a header under 1 MiB");
    // OpenEXR reads a known type's own size whatever the attribute declares, so a mismatch
    // would make it read the rest of the header from another offset than this walk checked.
    static const std::map<std::string, int> kFixed = {{"float", 4},     {"double", 8},
                                                      {"int", 4},       {"box2i", 16},
                                                      {"box2f", 16},    {"v2i", 8},
                                                      {"v2f", 8},       {"v2d", 16},
                                                      {"v3i", 12},      {"v3f", 12},
                                                      {"v3d", 24},      {"m33f", 36},
                                                      {"m33d", 72},     {"m44f", 64},
                                                      {"m44d", 128},    {"compression", 1},
                                                      {"lineOrder", 1}, {"envmap", 1},
                                                      {"rational", 8},  {"timecode", 8},
                                                      {"keycode", 28},  {"chromaticities", 32},
                                                      {"tiledesc", 9},  {"deepImageState", 1}};
    if (const auto f = kFixed.find(type); f != kFixed.end() && f->second != bytes)
      throw InputError(where, name,
                       fmt::format("expected {} bytes for an attribute of type {}, got {}",
                                   f->second, type, bytes));
    if (type == "box2i" && name == "dataWindow") {
      const int64_t x0 = int32_t(u32(pos)), y0 = int32_t(u32(pos + 4));
      const int64_t x1 = int32_t(u32(pos + 8)), y1 = int32_t(u32(pos + 12));
      width = x1 - x0 + 1;
      height = y1 - y0 + 1;
      if (width <= 0 || height <= 0 || width > 65536 || height > 65536 ||
          uint64_t(width) * uint64_t(height) > kMaxImageSamples)
        throw InputError(where, "dataWindow",
                         fmt::format("expected at most 65536 x 65536 and 2^30 pixels, got {}x{}",
                                     width, height));
    } else if (type == "chlist") {
      // Channels: name, int32 pixel type (0 uint, 1 half, 2 float), uint8 linear, 3 reserved,
      // int32 x and y sampling; a NUL ends the list.
      uint64_t at = pos, end = pos + uint64_t(bytes);
      line_bytes = 0;
      int count = 0;
      while (at < end && buf[at] != '\0') {
        const size_t name_end = buf.find('\0', at);
        if (name_end == std::string::npos || name_end + 17 > end)
          throw InputError(where, name, "expected a channel list that fits its attribute");
        const uint32_t pixel_type = u32(name_end + 1);
        if (pixel_type > 2)
          throw InputError(where, name, "expected channel types uint, half, float");
        line_bytes += pixel_type == 1 ? 2 : 4;
        at = name_end + 17;
        if (++count > 64) throw InputError(where, name, "expected at most 64 channels");
      }
      if (at + 1 != end)
        throw InputError(where, name, "expected the channel list to end with its attribute");
    } else if (type == "compression") {
      compression = uint8_t(buf[pos]);
    } else if (type == "preview") {
      if (bytes < 8 || uint64_t(u32(pos)) * u32(pos + 4) * 4 + 8 != uint64_t(bytes))
        throw InputError(where, name, "expected a preview whose pixels fill the attribute");
    }
    pos += uint64_t(bytes);
  }
  if (height < 0) throw InputError(where, "dataWindow", "expected a box2i data window");
  {
    // Scan lines per chunk by compression: none, RLE, ZIPS 1; ZIP, PXR24 16; PIZ, B44(A),
    // DWAA 32; DWAB 256. The offset table has one 8-byte entry per chunk.
    const int lines = compression == 3 || compression == 5 ? 16
                      : compression == 4 || compression == 6 || compression == 7 || compression == 8
                          ? 32
                      : compression == 9 ? 256
                                         : 1;
    const uint64_t chunks = (uint64_t(height) + lines - 1) / lines;
    // OpenEXR allocates a decompression buffer of one chunk's bytes before reading any.
    if (uint64_t(width) * line_bytes * uint64_t(lines) > (uint64_t(1) << 28))
      throw InputError(where, "channels",
                       fmt::format("expected chunks under 256 MiB, got {} lines of {} x {} bytes",
                                   lines, width, line_bytes));
    if (chunks * 8 > size - pos)
      throw InputError(where, "offsets",
                       fmt::format("the table of {} chunk offsets runs past the end of the file "
                                   "(truncated?)",
                                   chunks));
  }
}

}  // namespace

void WriteExr(const fs::path& path, const Image& image, ExrPixelType type,
              ExrCompression compression) {
  const auto names = ChannelNames(image.channels);
  if (names.empty() || image.width <= 0 || image.height <= 0 ||
      image.data.size() != image.pixels() * image.channels)
    throw RuntimeError(fmt::format("{}: cannot write an image of {}x{}x{} with {} samples as EXR",
                                   path.string(), image.width, image.height, image.channels,
                                   image.data.size()));
  AtomicOutput out(path);
  try {
    Imf::Header header(image.width, image.height);
    header.compression() =
        compression == ExrCompression::kPiz ? Imf::PIZ_COMPRESSION : Imf::ZIP_COMPRESSION;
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
  CheckExrHeader(path, where);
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

void WriteJpeg(const fs::path& path, const cv::Mat& image, int quality) {
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3))
    throw RuntimeError(
        fmt::format("{}: JPEG takes 8-bit images with 1 or 3 channels", path.string()));
  std::vector<uchar> bytes;
  if (!cv::imencode(".jpg", image, bytes, {cv::IMWRITE_JPEG_QUALITY, quality}))
    throw RuntimeError(fmt::format("{}: JPEG encoding failed", path.string()));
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
  const auto scale = float(std::exp2(exposure_stops));
  cv::Mat out(image.height, image.width, image.channels == 1 ? CV_8UC1 : CV_8UC3);
  auto encode = [scale](float v) {
    float x = std::clamp(v * scale, 0.f, 1.f);
    x = x <= 0.0031308f ? 12.92f * x : 1.055f * std::pow(x, 1.f / 2.4f) - 0.055f;
    return uchar(std::lround(x * 255.f));
  };
  for (int y = 0; y < image.height; ++y) {
    auto* row = out.ptr<uchar>(y);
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
