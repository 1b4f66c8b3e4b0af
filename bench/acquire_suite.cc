// `srf bench --suite acquire`: the capture on the simulated rig with the devices' timing model
// (the simulated devices run in real time here, so device calls take what a real rig's would):
// the software's share of the capture time and where it goes (setup, bracket analysis, waiting
// on a full queue, the tail after the last unit), adaptive against fixed brackets, HDR accuracy
// against the simulator's truth and against OpenCV's Debevec on the same brackets, and merge
// throughput against OpenCV's MergeDebevec on the same data.

#include <fmt/format.h>
#include <opencv2/photo.hpp>

#include "acquire/capture.h"
#include "acquire/hdr.h"
#include "acquire/journal.h"
#include "bench/harness.h"
#include "core/error.h"
#include "core/image.h"
#include "scan/layout.h"
#include "tests/acquire/capture_fixture.h"

namespace srf::bench {
namespace {

using acquire::testing::Accuracy;
using acquire::testing::HdrPath;
using acquire::testing::MeasureAccuracy;
using acquire::testing::OpenCvAccuracy;
using acquire::testing::SimBench;
using acquire::testing::TempDir;

std::string Replace(std::string s, const std::string& from, const std::string& to) {
  const size_t p = s.find(from);
  if (p == std::string::npos) throw RuntimeError(fmt::format("bench acquire: no \"{}\"", from));
  return s.replace(p, from.size(), to);
}

acquire::CaptureSummary RunCapture(const fs::path& rig, const fs::path& scan,
                                   const acquire::CaptureOptions& o) {
  SimBench bench(rig, true, /*speed=*/1);
  return acquire::Capture(bench.Request(scan, o, false));
}

double Share(const acquire::CaptureSummary& s) { return 100 * s.software_s / s.device_model_s; }

// Where a capture's software time went, and how busy the merge and writer threads were.
void AddBreakdown(const std::string& tag, const acquire::CaptureSummary& s, SuiteReport* rep) {
  rep->AddFigure(tag + ": software time, setup (response recovery)", s.setup_s, "s");
  rep->AddFigure(tag + ": software time, bracket analysis", s.analysis_s, "s");
  rep->AddFigure(tag + ": software time, waiting on a full queue", s.queue_wait_s, "s");
  rep->AddFigure(tag + ": software time, tail after the last unit", s.tail_s, "s");
  rep->AddFigure(tag + ": software time, other control-thread work", s.control_other_s, "s");
  rep->AddFigure(tag + ": merge thread busy", s.merge_busy_s, "s");
  rep->AddFigure(tag + ": writer thread busy", s.write_busy_s, "s");
}

// Units, device and software time of a fixed (f) and an adaptive (a) capture, where the software
// time went, and the software share against its target; `raw` and `plus_raw` name a fixed
// capture that kept its raw frames.
void AddTimes(const std::string& tag, const acquire::CaptureSummary& f,
              const acquire::CaptureSummary& a, const std::string& raw, const std::string& plus_raw,
              SuiteReport* rep) {
  rep->AddFigure(tag + ": units", double(f.units_written), "units");
  rep->AddFigure(tag + ": device time, fixed bracket (timing model)", f.device_model_s, "s");
  rep->AddFigure(tag + ": wall time, fixed bracket", f.wall_s, "s");
  rep->AddFigure(tag + ": software time, fixed bracket" + raw, f.software_s, "s");
  rep->AddFigure(tag + ": device time, adaptive (timing model)", a.device_model_s, "s");
  rep->AddFigure(tag + ": software time, adaptive", a.software_s, "s");
  AddBreakdown(tag + ", fixed", f, rep);
  AddBreakdown(tag + ", adaptive", a, rep);
  rep->AddTarget(tag + ": software share of capture time, fixed bracket" + plus_raw, Share(f), "%",
                 "<=", 5, "capture target");
  rep->AddTarget(tag + ": software share of capture time, adaptive", Share(a), "%", "<=", 5,
                 "capture target");
}

void RigWorkload(const std::string& tag, const fs::path& rig, SuiteReport* rep) {
  TempDir dir;
  acquire::CaptureOptions fixed;
  fixed.targets = false;  // the simulator does not render the target and the sphere yet
  fixed.keep_raw = true;  // OpenCV's baseline needs the brackets
  const acquire::CaptureSummary f = RunCapture(rig, dir.path / "fixed", fixed);
  acquire::CaptureOptions adaptive = fixed;
  adaptive.bracket = acquire::BracketMode::kAdaptive;
  adaptive.keep_raw = false;
  const acquire::CaptureSummary a = RunCapture(rig, dir.path / "adaptive", adaptive);

  AddTimes(tag, f, a, " (with --keep-raw)", " + raw", rep);
  rep->AddFigure(tag + ": exposures, fixed four", double(f.exposures_taken), "exposures");
  rep->AddFigure(tag + ": exposures, adaptive (taken)", double(a.exposures_taken), "exposures");
  rep->AddFigure(tag + ": exposures, adaptive (merged)", double(a.exposures_kept), "exposures");
  rep->AddFigure(tag + ": exposures saved by adaptive brackets",
                 100.0 * double(f.exposures_taken - a.exposures_taken) / double(f.exposures_taken),
                 "%");

  const Rig r = LoadRig(rig.string());
  const fs::path fscan = dir.path / "fixed", ascan = dir.path / "adaptive";
  const Accuracy ours = MeasureAccuracy(fscan, [&](int c, const nlohmann::json& line) {
    return ReadExr(fscan / layout::Exr(HdrPath(r, c, line)));
  });
  const Accuracy ad = MeasureAccuracy(ascan, [&](int c, const nlohmann::json& line) {
    return ReadExr(ascan / layout::Exr(HdrPath(r, c, line)));
  });
  const Accuracy cv = OpenCvAccuracy(fscan);
  rep->AddTarget(tag + ": median relative radiance error, well-exposed object samples", ours.well,
                 "", "<=", 0.02, "capture target");
  rep->AddFigure(tag + ": median relative radiance error, other object samples", ours.other, "");
  rep->AddTarget(tag + ": median relative radiance error, adaptive, well exposed", ad.well, "",
                 "<=", 0.02, "capture target");
  rep->AddFigure(tag + ": median relative radiance error, OpenCV Debevec, well exposed", cv.well,
                 "");
  rep->AddFigure(tag + ": median relative radiance error, OpenCV Debevec, others", cv.other, "");
  rep->AddTarget(tag + ": radiance error ours / OpenCV Debevec", ours.well / cv.well, "x", "<=", 1,
                 "capture target");

  // Merge throughput on one object bracket of camera 0, on the 8-bit data OpenCV takes.
  nlohmann::json line;
  const acquire::Journal journal = acquire::Journal::Open(fscan / layout::kJournal);
  for (const auto& l : journal.lines())
    if (l.value("type", "") == "unit" && l["kind"] == "object") {
      line = l;
      break;
    }
  acquire::Bracket b8;
  std::vector<float> times;
  const auto us = line["exposures_us"][r.cameras[0].id].get<std::vector<double>>();
  for (size_t k = 0; k < us.size(); ++k) {
    cv::Mat m = ReadPng(fscan / layout::RawFrame(HdrPath(r, 0, line), int(k))), m8;
    m.convertTo(m8, CV_8U, 255.0 / ((1 << r.cameras[0].bit_depth) - 1));
    b8.images.push_back(m8);
    b8.exposure_s.push_back(us[k] * 1e-6);
    times.push_back(float(us[k] * 1e-6));
  }
  acquire::HdrOptions ho;
  ho.saturation_level = 255;
  const acquire::ResponseCurve g8 = acquire::RecoverResponse({b8}, ho);
  cv::Mat cv_response, cv_hdr;
  cv::createCalibrateDebevec()->process(b8.images, cv_response, times);
  auto merge = cv::createMergeDebevec();
  const auto px = double(b8.images[0].total());
  const double t_ours = MedianSeconds(5, [&] { acquire::MergeHdr(b8, g8); });
  const double t_cv =
      MedianSeconds(5, [&] { merge->process(b8.images, cv_hdr, times, cv_response); });
  rep->AddFigure(tag + ": HDR merge throughput, ours", px / t_ours, "pixels/s");
  rep->AddFigure(tag + ": HDR merge throughput, OpenCV MergeDebevec", px / t_cv, "pixels/s");
  rep->AddFigure(tag + ": HDR merge throughput ours / OpenCV", t_cv / t_ours, "x");
}

// The capture's steady state at the doll's 1360x1032: 60 lamp units of one table step (15 arm
// positions x 4 lamps) with the cameras replaying their frames (sim.replay_frames), so the
// simulator's rendering, which a real rig's cameras do not put on the host, leaves the two cores
// to the capture software. The frames are of the doll under one lamp, not of each unit's state:
// no accuracy is measured here, only the software's share of the device time.
void SteadyStateWorkload(const std::string& tag, const fs::path& rig, SuiteReport* rep) {
  TempDir dir;
  acquire::CaptureOptions fixed;
  fixed.targets = false;
  const acquire::CaptureSummary f = RunCapture(rig, dir.path / "fixed", fixed);
  acquire::CaptureOptions adaptive = fixed;
  adaptive.bracket = acquire::BracketMode::kAdaptive;
  const acquire::CaptureSummary a = RunCapture(rig, dir.path / "adaptive", adaptive);
  AddTimes(tag, f, a, "", "", rep);
}

}  // namespace

// sim-small with 2 of its 12 table steps (every camera, lamp and arm position: 52 units), in
// real time; with --doll also sim-doll with 1 table step and 2 arm positions (10 units), and the
// steady state of sim-doll's 60 lamp units of one table step with its frames replayed.
void AcquireSuite(const BenchOptions& o, SuiteReport* rep) {
  TempDir dir;
  const fs::path rigs = fs::path(SRF_SOURCE_DIR) / "configs/rigs";
  const fs::path small = dir.path / "sim-small-2steps.yaml";
  std::string text = ReadFile(rigs / "sim-small.yaml");
  acquire::testing::WriteText(small, Replace(text, "  steps: 12\n", "  steps: 2\n"));
  RigWorkload("sim-small (2 table steps)", small, rep);
  if (o.doll) {
    const fs::path doll = dir.path / "sim-doll-reduced.yaml";
    text = ReadFile(rigs / "sim-doll.yaml");
    text = Replace(text, "  steps: 72\n", "  steps: 1\n");
    text = Replace(text, "  positions: 15\n", "  positions: 2\n");
    acquire::testing::WriteText(doll, text);
    RigWorkload("sim-doll (1 table step, 2 arm positions)", doll, rep);
    const fs::path steady = dir.path / "sim-doll-steady.yaml";
    text = ReadFile(rigs / "sim-doll.yaml");
    text = Replace(text, "  steps: 72\n", "  steps: 1\n");
    text = Replace(text, "\nsim:\n", "\nsim:\n  replay_frames: true\n");
    acquire::testing::WriteText(steady, text);
    SteadyStateWorkload("sim-doll steady state (1 table step, 60 lamp units, frames replayed)",
                        steady, rep);
  }
}

}  // namespace srf::bench
