#pragma once
// Helpers of the capture tests: a cut-down simulated rig (two cameras of sim-small, two table
// steps, two arm positions, two lamps, 64x64 pixels, faster axes) and a capture of it on the
// simulated devices, in this process.

#include <algorithm>
#include <atomic>
#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <string>

#include <fmt/format.h>
#include <opencv2/photo.hpp>

#include "acquire/capture.h"
#include "acquire/journal.h"
#include "core/fs.h"
#include "core/image.h"
#include "core/rig.h"
#include "scan/layout.h"
#include "sim/devices/register.h"
#include "sim/devices/scaled_clock.h"
#include "sim/register_cameras.h"
#include "sim/sim_operator.h"
#include "sim/sim_world.h"

namespace srf::acquire::testing {

// The tiny rig's text; `sim_extra` is appended inside its sim section (faults), `cameras` may
// replace the two sim cameras (the GigE Vision test).
inline std::string TinyRigYaml(const std::string& sim_extra = "", int size = 64) {
  const double f = 800.0 * size / 256, c = (size - 1) / 2.0;
  std::string cams;
  const char* eyes[] = {"[0.9962, 0.0000, 0.1872]", "[0.6820, 0.0000, 0.8314]"};
  for (int i = 0; i < 2; ++i)
    cams += fmt::format(R"(  - id: cam{}
    width: {}
    height: {}
    pixel_format: RGB16
    bit_depth: 12
    intrinsics: {{fx: {}, fy: {}, cx: {}, cy: {}, k1: -0.05, k2: 0.01}}
    cam_from_rig: {{eye_m: {}, look_at: [0, 0, 0.1]}}
    exposure_min_us: 20
    exposure_max_us: 500000
    readout_s: 0.03
)",
                        i, size, size, f, f, c, c, eyes[i]);
  return fmt::format(R"(rig:
  name: tiny
  backend: sim
cameras:
{}turntable:
  steps: 2
  steps_per_rev: 3200
  microsteps: 16        # the Tic's step mode, 1/16 (200 full steps per revolution)
  set_step_mode: true   # a Tic as shipped is in full step: the driver sets 1/16
  gear_ratio: 18
  speed_deg_s: 90
  accel_deg_s2: 180
lamp_arm:
  positions: 2
  steps_per_rev: 3200
  microsteps: 16        # the Tic's step mode, 1/16 (200 full steps per revolution)
  set_step_mode: true   # a Tic as shipped is in full step: the driver sets 1/16
  gear_ratio: 10
  speed_deg_s: 60
  accel_deg_s2: 120
lamps:
  - id: lamp0
    line: {{chip: simchip0, offset: 0}}
    elevation_deg: 10
    azimuth_deg: 30
    distance_m: 1.5
  - id: lamp1
    line: {{chip: simchip0, offset: 1}}
    elevation_deg: 50
    azimuth_deg: 30
    distance_m: 1.5
backlight: {{chip: simchip0, offset: 16}}
sim:
  scene: doll
  seed: 1
  samples_per_pixel: 1
{})",
                     cams, sim_extra);
}

// A temporary folder removed at the end of the test.
struct TempDir {
  fs::path path;
  TempDir() {
    char tmpl[] = "/tmp/srf_acquire_XXXXXX";
    path = ::mkdtemp(tmpl);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

// The simulated devices of a rig, registered in a registry, on one scaled clock.
struct SimBench {
  Rig rig;
  std::shared_ptr<sim::SimWorld> world;
  std::shared_ptr<sim::WorldState> state;
  std::shared_ptr<hw::Clock> clock;
  hw::DeviceRegistry registry;
  std::unique_ptr<sim::SimOperator> op;
  explicit SimBench(const fs::path& rig_path, bool sim_cameras = true, double speed = 10) {
    rig = LoadRig(rig_path.string());
    world = std::shared_ptr<sim::SimWorld>(sim::SimWorld::FromRig(rig));
    state = std::make_shared<sim::WorldState>(int(rig.lamps.size()));
    clock = sim::ScaledClock(speed);
    registry = hw::RealBackends();
    sim::RegisterSimDevices(&registry, rig, state, clock);
    if (sim_cameras) sim::RegisterSimCameras(&registry, world, state, clock);
    op = std::make_unique<sim::SimOperator>(state);
  }
  CaptureRequest Request(const fs::path& scan, const CaptureOptions& options, bool resume) {
    CaptureRequest r;
    r.rig_path = rig.source;
    r.scan = scan;
    r.resume = resume;
    r.options = options;
    r.registry = &registry;
    r.clock = clock;
    r.op = op.get();
    r.show_progress = false;
    return r;
  }
};

inline void WriteText(const fs::path& p, const std::string& s) {
  fs::create_directories(p.parent_path());
  WriteFileAtomic(p, s);
}

// Every file under the capture's data folders, relative path -> bytes.
inline std::map<std::string, std::string> DataFiles(const fs::path& scan) {
  std::map<std::string, std::string> out;
  for (const char* d : {layout::kHdr, layout::kBackgrounds, layout::kTargets, layout::kResponses}) {
    if (!fs::exists(scan / d)) continue;
    for (const auto& e : fs::recursive_directory_iterator(scan / d))
      if (e.is_regular_file()) out[fs::relative(e.path(), scan).string()] = ReadFile(e.path());
  }
  return out;
}

// The journal's lines without the fields that depend on timing (and on faults' retries).
inline std::vector<std::string> JournalContent(const fs::path& scan) {
  std::vector<std::string> lines;
  const std::string text = ReadFile(scan / layout::kJournal);
  size_t pos = 0;
  while (pos < text.size()) {
    const size_t end = text.find('\n', pos);
    auto j = nlohmann::json::parse(text.substr(pos, end - pos));
    for (const auto& f : {"device_s", "wall_s", "retries"}) j.erase(f);
    lines.push_back(j.dump());
    pos = end + 1;
  }
  return lines;
}

struct Accuracy {
  double well = 0, other = 0;  // median relative error after the per-camera scale
  int64_t well_samples = 0, other_samples = 0;
};

// Median relative error of merged images against the simulator's true radiance, over object
// samples (pixel and channel) that some exposure of the unit's bracket exposes well (hat weight
// at least 0.25 for the noiseless value), after fitting one scale per camera: the median of
// truth / merged over those samples. `merged(cam, unit line)` returns RGB float radiance.
inline Accuracy MeasureAccuracy(const fs::path& scan,
                                const std::function<Image(int, const nlohmann::json&)>& merged) {
  const Rig rig = LoadRig((scan / layout::kRig).string());
  auto world = sim::SimWorld::FromRig(rig);
  const int L = int(rig.lamps.size());
  std::vector<std::vector<double>> well_ratio(rig.cameras.size());
  struct Sample {
    int cam;
    double truth, got;
    bool well;
  };
  std::vector<Sample> samples;
  const Journal journal = Journal::Open(scan / layout::kJournal);
  for (const auto& line : journal.lines()) {
    if (line.value("type", "") != "unit" || line["kind"] != "object") continue;
    for (int c = 0; c < int(rig.cameras.size()); ++c) {
      Image alpha;
      const Image truth =
          world->RenderView(c, line["step"].get<int>(),
                            line["arm"].get<int>() * L + line["lamp"].get<int>(), false, &alpha);
      const Image got = merged(c, line);
      const sim::Sensor sensor = world->MakeSensor(c);
      const double black = sensor.BlackDn(), sat = sensor.MaxDn();
      const double margin = 0.25 * 0.5 * (sat - black);
      const auto times = line["exposures_us"][rig.cameras[c].id].get<std::vector<double>>();
      for (int y = 0; y < truth.height; ++y)
        for (int x = 0; x < truth.width; ++x) {
          if (alpha.at(x, y, 0) < 0.999) continue;
          for (int ch = 0; ch < 3; ++ch) {
            const double t = truth.at(x, y, ch);
            if (!(t > 0)) continue;
            bool well = false;
            for (double us : times) {
              const double dn = sensor.ExpectedDn(t, us * 1e-6, 0);
              well |= dn >= black + margin && dn <= sat - margin;
            }
            samples.push_back({c, t, got.at(x, y, ch), well});
            if (well && got.at(x, y, ch) > 0) well_ratio[c].push_back(t / got.at(x, y, ch));
          }
        }
    }
  }
  std::vector<double> scale(rig.cameras.size(), 1.0);
  for (size_t c = 0; c < scale.size(); ++c) {
    auto& r = well_ratio[c];
    if (r.empty()) continue;
    std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
    scale[c] = r[r.size() / 2];
  }
  std::vector<double> well, other;
  for (const auto& s : samples)
    (s.well ? well : other).push_back(std::abs(scale[s.cam] * s.got - s.truth) / s.truth);
  auto median = [](std::vector<double> v) {
    if (v.empty()) return std::nan("");
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  return {median(well), median(other), int64_t(well.size()), int64_t(other.size())};
}

inline std::string HdrPath(const Rig& rig, int c, const nlohmann::json& line) {
  return layout::HdrStem(rig.cameras[c].id, line["step"].get<int>(), line["arm"].get<int>(),
                         line["lamp"].get<int>());
}

// The same measure for OpenCV's CalibrateDebevec + MergeDebevec on the scan's raw brackets
// (--keep-raw), reduced to the 8 bits CalibrateDebevec takes, its response recovered per camera
// from the camera's first object bracket.
inline Accuracy OpenCvAccuracy(const fs::path& scan) {
  const Rig rig = LoadRig((scan / layout::kRig).string());
  std::vector<cv::Mat> cv_response(rig.cameras.size());
  return MeasureAccuracy(scan, [&](int c, const nlohmann::json& line) {
    std::vector<cv::Mat> ims;
    std::vector<float> times;
    const double max_dn = (1 << rig.cameras[c].bit_depth) - 1;
    const auto us = line["exposures_us"][rig.cameras[c].id].get<std::vector<double>>();
    for (size_t k = 0; k < us.size(); ++k) {
      cv::Mat m = ReadPng(scan / layout::RawFrame(HdrPath(rig, c, line), int(k))), m8;
      m.convertTo(m8, CV_8U, 255.0 / max_dn);
      ims.push_back(m8);
      times.push_back(float(us[k] * 1e-6));
    }
    if (cv_response[c].empty()) cv::createCalibrateDebevec()->process(ims, cv_response[c], times);
    cv::Mat hdr;
    cv::createMergeDebevec()->process(ims, hdr, times, cv_response[c]);
    Image img(hdr.cols, hdr.rows, 3);
    for (int y = 0; y < hdr.rows; ++y)
      for (int x = 0; x < hdr.cols; ++x)
        for (int ch = 0; ch < 3; ++ch) img.at(x, y, ch) = hdr.at<cv::Vec3f>(y, x)[2 - ch];
    return img;
  });
}

}  // namespace srf::acquire::testing
