// The capture's EXR writer: OpenEXR's lossless compressions on the images a capture writes (the
// simulator's doll at the rig's resolution, half-float RGB, as core/image.cc writes them), size
// against encoding time, on one thread and on OpenEXR's thread pool. Files go to /dev/shm where
// it exists, so the figures are the encoder's, not the disk's. Every file is read back and
// compared with the halves written: a compression that changed a value would be reported.
//
//   srf_exr_bench [--rig configs/rigs/sim-doll.yaml] [--views 3] [--repeats 5] [--threads 1,2]
//                 [--images DIR] [--out exr-bench.json]
// --images encodes the RGB EXR files of a folder instead (a captured scan's hdr/<cam>/, whose
// sensor noise the simulator's truth lacks), the first --views of them.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include <Imath/half.h>
#include <ImfChannelList.h>
#include <ImfCompression.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfThreading.h>
#include <fmt/format.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/fs.h"
#include "core/image.h"
#include "core/rig.h"
#include "sim/sim_world.h"

namespace {

namespace fs = srf::fs;

struct Codec {
  const char* name;
  Imf::Compression compression;
};

// OpenEXR's lossless compressions (PXR24 is lossless for half only, B44 and DWA are lossy).
constexpr Codec kCodecs[] = {{"none", Imf::NO_COMPRESSION},
                             {"rle", Imf::RLE_COMPRESSION},
                             {"zips", Imf::ZIPS_COMPRESSION},
                             {"zip", Imf::ZIP_COMPRESSION},
                             {"piz", Imf::PIZ_COMPRESSION}};

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void Write(const std::string& path, const std::vector<half>& rgb, int w, int h,
           Imf::Compression c) {
  Imf::Header header(w, h);
  header.compression() = c;
  for (const char* n : {"R", "G", "B"}) header.channels().insert(n, Imf::Channel(Imf::HALF));
  Imf::FrameBuffer fb;
  char* base = const_cast<char*>(reinterpret_cast<const char*>(rgb.data()));
  const size_t xs = 3 * sizeof(half);
  for (int k = 0; k < 3; ++k)
    fb.insert(std::string(1, "RGB"[k]), Imf::Slice(Imf::HALF, base + k * sizeof(half), xs, xs * w));
  Imf::OutputFile file(path.c_str(), header);
  file.setFrameBuffer(fb);
  file.writePixels(h);
}

// Bits that differ between the file's halves and those written (0 for a lossless codec).
int64_t DifferingSamples(const std::string& path, const std::vector<half>& rgb, int w, int h) {
  std::vector<half> back(rgb.size());
  Imf::InputFile file(path.c_str());
  Imf::FrameBuffer fb;
  const size_t xs = 3 * sizeof(half);
  for (int k = 0; k < 3; ++k)
    fb.insert(
        std::string(1, "RGB"[k]),
        Imf::Slice(Imf::HALF, reinterpret_cast<char*>(back.data()) + k * sizeof(half), xs, xs * w));
  file.setFrameBuffer(fb);
  file.readPixels(0, h - 1);
  int64_t differ = 0;
  for (size_t i = 0; i < rgb.size(); ++i) differ += rgb[i].bits() != back[i].bits();
  return differ;
}

std::vector<int> ParseList(const std::string& s) {
  std::vector<int> out;
  size_t at = 0;
  while (at < s.size()) {
    const size_t comma = std::min(s.find(',', at), s.size());
    out.push_back(std::stoi(s.substr(at, comma - at)));
    at = comma + 1;
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"OpenEXR's lossless compressions on captured images: size against encoding time"};
  std::string rig_path = std::string(SRF_SOURCE_DIR) + "/configs/rigs/sim-doll.yaml";
  std::string out = "exr-bench.json", thread_list = "1,2";
  int views = 3, repeats = 5;
  app.add_option("--rig", rig_path, "simulated rig whose images are encoded");
  app.add_option("--views", views, "views of the object (spread over the rig), under lamp 0");
  app.add_option("--repeats", repeats, "encodings per image and setting (the median is kept)")
      ->check(CLI::PositiveNumber);
  app.add_option("--threads", thread_list, "OpenEXR thread pool sizes, e.g. 1,2");
  std::string images_dir;
  app.add_option("--images", images_dir, "encode this folder's RGB EXR files instead");
  app.add_option("--out", out, "results JSON");
  CLI11_PARSE(app, argc, argv);
  try {
    std::vector<std::vector<half>> images;
    int w = 0, h = 0;
    std::string source;
    if (!images_dir.empty()) {
      std::vector<fs::path> files;
      for (const auto& e : fs::directory_iterator(images_dir))
        if (e.path().extension() == ".exr") files.push_back(e.path());
      std::sort(files.begin(), files.end());
      for (const auto& f : files) {
        if (int(images.size()) == views) break;
        const srf::Image img = srf::ReadExr(f);
        if (img.channels != 3 || (w > 0 && (img.width != w || img.height != h))) continue;
        w = img.width, h = img.height;
        images.emplace_back(img.data.begin(), img.data.end());
      }
      if (images.empty()) throw std::runtime_error(images_dir + ": no RGB EXR files");
      source = images_dir;
    } else {
      const srf::Rig rig = srf::LoadRig(rig_path);
      auto world = srf::sim::SimWorld::FromRig(rig);
      const int cams = int(rig.cameras.size()), all_views = cams * rig.turntable.steps;
      w = rig.cameras[0].intrinsics.width, h = rig.cameras[0].intrinsics.height;
      for (int k = 0; k < views; ++k) {
        const int v = int(int64_t(k) * all_views / views);
        const srf::Image img = world->RenderView(v % cams, v / cams, 0);
        images.emplace_back(img.data.begin(), img.data.end());
      }
      source = rig.name + " (the simulator's truth)";
    }
    const fs::path dir = fs::exists("/dev/shm") ? fs::path("/dev/shm") : fs::temp_directory_path();
    const std::string path = (dir / fmt::format("srf-exr-bench-{}.exr", ::getpid())).string();
    const double raw_bytes = double(w) * h * 3 * sizeof(half);
    nlohmann::json rows = nlohmann::json::array();
    fmt::print("{}: {} images of {}x{} (half RGB, {:.2f} MB each), median of {} encodings\n",
               source, images.size(), w, h, raw_bytes / 1e6, repeats);
    fmt::print("{:6} {:>7} {:>10} {:>7} {:>10} {:>8}\n", "codec", "threads", "MB/image", "ratio",
               "ms/image", "Mpix/s");
    for (const Codec& codec : kCodecs)
      for (int threads : ParseList(thread_list)) {
        Imf::setGlobalThreadCount(threads <= 1 ? 0 : threads);
        double seconds = 0, bytes = 0;
        int64_t differ = 0;
        for (const auto& rgb : images) {
          std::vector<double> t;
          for (int r = 0; r < repeats; ++r) {
            const auto t0 = std::chrono::steady_clock::now();
            Write(path, rgb, w, h, codec.compression);
            t.push_back(Seconds(t0));
          }
          std::nth_element(t.begin(), t.begin() + t.size() / 2, t.end());
          seconds += t[t.size() / 2];
          bytes += double(fs::file_size(path));
          differ += DifferingSamples(path, rgb, w, h);
        }
        const double n = double(images.size());
        rows.push_back({{"codec", codec.name},
                        {"threads", threads},
                        {"bytes_per_image", bytes / n},
                        {"ratio", raw_bytes * n / bytes},
                        {"seconds_per_image", seconds / n},
                        {"mpix_per_s", double(w) * h * n / seconds / 1e6},
                        {"differing_samples", differ}});
        fmt::print("{:6} {:>7} {:>10.3f} {:>6.2f}x {:>10.1f} {:>8.1f}{}\n", codec.name, threads,
                   bytes / n / 1e6, raw_bytes * n / bytes, 1e3 * seconds / n,
                   double(w) * h * n / seconds / 1e6,
                   differ ? fmt::format("  ({} samples differ)", differ) : "");
      }
    fs::remove(path);
    const nlohmann::json j = {{"benchmark", "EXR compression of captured images"},
                              {"images_from", source},
                              {"image_size", {w, h}},
                              {"images", images.size()},
                              {"repeats", repeats},
                              {"raw_bytes_per_image", raw_bytes},
                              {"results", rows}};
    srf::WriteFileAtomic(out, j.dump(2) + "\n");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "srf_exr_bench: %s\n", e.what());
    return 1;
  }
  return 0;
}
