#include "acquire/plan.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <fmt/format.h>

#include "core/error.h"

namespace srf::acquire {
namespace {

int BytesPerPixel(const CameraConfig& c) {
  const std::string& f = c.pixel_format;
  if (f == "Mono8" || f.rfind("Bayer", 0) == 0) return 1;
  if (f == "Mono16") return 2;
  if (f == "RGB8") return 3;
  return 6;  // RGB16
}

std::string Bytes(double b) {
  const char* unit[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  int i = 0;
  while (b >= 1024 && i < 4) b /= 1024, ++i;
  return fmt::format("{:.1f} {}", b, unit[i]);
}

std::string Duration(double s) {
  const int64_t t = int64_t(std::llround(s));
  if (t >= 3600) return fmt::format("{}h {:02}m {:02}s", t / 3600, (t / 60) % 60, t % 60);
  if (t >= 60) return fmt::format("{}m {:02}s", t / 60, t % 60);
  return fmt::format("{:.1f} s", s);
}

}  // namespace

bool IsCaptureOptionAddedLater(const std::string& key) { return key == "backlit_silhouettes"; }

const char* UnitKindName(UnitKind k) {
  switch (k) {
    case UnitKind::kBackground:
      return "background";
    case UnitKind::kBacklight:
      return "backlight";
    case UnitKind::kTarget:
      return "target";
    case UnitKind::kMirrorSphere:
      return "mirror-sphere";
    case UnitKind::kObject:
      return "object";
    case UnitKind::kObjectBacklit:
      return "object-backlit";
  }
  return "?";
}

std::string CaptureOptions::Check() const {
  if (max_exposures < 1 || max_exposures > 16) return "max_exposures: expected 1..16";
  std::stringstream in(exposures_us);
  std::string item;
  int n = 0;
  double last = 0;
  while (std::getline(in, item, ',')) {
    size_t pos = 0;
    double v = 0;
    try {
      v = std::stod(item, &pos);
    } catch (const std::exception&) {
      pos = 0;
    }
    if (pos == 0 || pos != item.size() || !(v > 0))
      return fmt::format("exposures_us: expected positive numbers separated by commas, got \"{}\"",
                         item);
    if (v <= last) return "exposures_us: expected increasing times";
    last = v;
    ++n;
  }
  if (n < 1 || n > 16) return "exposures_us: expected 1 to 16 times";
  if (!(meter_us > 0)) return "meter_us: expected a positive time";
  if (!(dynamic_range >= 1)) return "dynamic_range: expected at least 1";
  if (!(well_weight > 0 && well_weight < 0.9))
    return "well_weight: expected more than 0, below 0.9";
  if (camera_retries < 0 || camera_retries > 100) return "camera_retries: expected 0..100";
  if (queue_depth < 1 || queue_depth > 64) return "queue_depth: expected 1..64";
  return {};
}

std::vector<double> CaptureOptions::FixedExposures() const {
  std::vector<double> t;
  std::stringstream in(exposures_us);
  std::string item;
  while (std::getline(in, item, ',')) t.push_back(std::stod(item) * 1e-6);
  return t;
}

int64_t CapturePlan::Count(UnitKind kind) const {
  return std::count_if(units.begin(), units.end(),
                       [&](const CaptureUnit& u) { return u.kind == kind; });
}

std::vector<double> ResponseExposures(const Rig& rig) {
  double emin = 1e9, emax = 0;
  for (const auto& c : rig.cameras) {
    emin = std::min(emin, c.exposure_min_us * 1e-6);
    emax = std::max(emax, c.exposure_max_us * 1e-6);
  }
  std::vector<double> t;
  for (double e = emin; e <= emax * 1.0001 && t.size() < 24; e *= 2) t.push_back(e);
  return t;
}

double MoveSeconds(const AxisConfig& axis, double degrees) {
  const double d = std::abs(degrees), v = axis.speed_deg_s, a = axis.accel_deg_s2;
  if (d == 0) return 0;
  return d >= v * v / a ? d / v + v / a : 2 * std::sqrt(d / a);
}

CapturePlan PlanCapture(const Rig& rig, const CaptureOptions& o) {
  CapturePlan plan;
  const int steps = rig.turntable.steps, arms = rig.NumArmPositions(),
            lamps = int(rig.lamps.size());
  if (o.backgrounds)
    for (int s = 0; s < steps; ++s) {
      plan.units.push_back({UnitKind::kBackground, s, -1, -1});
      if (rig.backlight) plan.units.push_back({UnitKind::kBacklight, s, -1, -1});
    }
  if (o.targets && rig.target)
    for (int s = 0; s < steps; ++s) plan.units.push_back({UnitKind::kTarget, s, -1, -1});
  if (o.targets && rig.mirror_sphere)
    for (int a = 0; a < arms; ++a)
      for (int l = 0; l < lamps; ++l) plan.units.push_back({UnitKind::kMirrorSphere, 0, a, l});
  if (o.backlit_silhouettes && !rig.backlight)
    throw InputError(rig.source.string(), "backlight",
                     "a backlight, for acquire.backlit_silhouettes (the object against it)");
  for (int s = 0; s < steps; ++s) {
    if (o.backlit_silhouettes) plan.units.push_back({UnitKind::kObjectBacklit, s, -1, -1});
    for (int a = 0; a < arms; ++a)
      for (int l = 0; l < lamps; ++l) plan.units.push_back({UnitKind::kObject, s, a, l});
  }

  const std::vector<double> fixed = o.FixedExposures();
  const int per_bracket = o.bracket == BracketMode::kFixed ? int(fixed.size()) : o.max_exposures;
  // Bracket time: the fixed times, or for an adaptive bracket the geometric series from the
  // cameras' shortest to longest exposure (an upper bound on what metering will choose).
  double bracket_s = 0, readout = 0;
  double emin = 1e9, emax = 0;
  for (const auto& c : rig.cameras) {
    readout = std::max(readout, c.readout_s);
    emin = std::min(emin, c.exposure_min_us * 1e-6);
    emax = std::max(emax, c.exposure_max_us * 1e-6);
  }
  if (o.bracket == BracketMode::kFixed) {
    for (double t : fixed) bracket_s += t + readout;
  } else {
    const double ratio = per_bracket > 1 ? std::pow(emax / emin, 1.0 / (per_bracket - 1)) : 1;
    for (int j = 0; j < per_bracket; ++j) bracket_s += emin * std::pow(ratio, j) + readout;
  }
  plan.response_exposures_s = ResponseExposures(rig);
  plan.response_s = emin + readout;  // the dark frame
  for (double t : plan.response_exposures_s) plan.response_s += t + readout;
  int64_t frame_bytes = 0, hdr_bytes = 0;
  for (const auto& c : rig.cameras) {
    frame_bytes += int64_t(c.intrinsics.width) * c.intrinsics.height * BytesPerPixel(c);
    hdr_bytes += int64_t(c.intrinsics.width) * c.intrinsics.height * 3 * 2;
  }
  const int64_t n_cams = int64_t(rig.cameras.size());
  const int64_t n_units = int64_t(plan.units.size());
  plan.exposures = n_units * per_bracket * n_cams;
  plan.raw_bytes = n_units * per_bracket * frame_bytes;
  plan.hdr_bytes = n_units * hdr_bytes;
  plan.exposure_s = double(n_units) * bracket_s;
  // Motion: the table steps once per step in each pass; the arm visits every position per step
  // and returns to the first.
  const double table_step = 360.0 / steps;
  const int passes = (o.backgrounds ? 1 : 0) + (o.targets && rig.target ? 1 : 0) + 1;
  plan.motion_s += passes * steps * MoveSeconds(rig.turntable, table_step);
  if (rig.lamp_arm && arms > 1) {
    double sweep = 0;
    for (int a = 1; a < arms; ++a)
      sweep += MoveSeconds(*rig.lamp_arm, rig.ArmDeg(a) - rig.ArmDeg(a - 1));
    sweep += MoveSeconds(*rig.lamp_arm, rig.ArmDeg(arms - 1) - rig.ArmDeg(0));
    plan.motion_s += (steps + (o.targets && rig.mirror_sphere ? 1 : 0)) * sweep;
  }
  return plan;
}

std::string DescribePlan(const Rig& rig, const CapturePlan& p, const CaptureOptions& o) {
  std::string s =
      fmt::format("capture plan for rig {} ({} cameras, {} table steps, {} lamp directions)\n",
                  rig.name, rig.cameras.size(), rig.turntable.steps, rig.NumLampDirections());
  for (UnitKind k : {UnitKind::kBackground, UnitKind::kBacklight, UnitKind::kTarget,
                     UnitKind::kMirrorSphere, UnitKind::kObjectBacklit, UnitKind::kObject}) {
    const int64_t n = p.Count(k);
    if (n) s += fmt::format("  {:<14} {:>8} brackets\n", UnitKindName(k), n);
  }
  s += fmt::format(
      "  bracket: {} ({} exposures{})\n", NameOf(o.bracket),
      o.bracket == BracketMode::kFixed ? int(o.FixedExposures().size()) : o.max_exposures,
      o.bracket == BracketMode::kFixed ? ": " + o.exposures_us + " us" : " at most");
  s += fmt::format("  exposures      {:>8} (all cameras)\n", p.exposures);
  s += fmt::format("  raw data       {:>12}{}\n", Bytes(double(p.raw_bytes)),
                   o.keep_raw ? " (kept)" : " (merged as it goes, not kept)");
  s += fmt::format("  HDR images     {:>12} (half-float RGB, before compression)\n",
                   Bytes(double(p.hdr_bytes)));
  s += fmt::format("  response       {} exposures per camera (dark frame and a dense bracket)\n",
                   p.response_exposures_s.size() + 1);
  s += fmt::format("  device time    {} (exposure and readout {}, motion {}, response {})\n",
                   Duration(p.DeviceSeconds()), Duration(p.exposure_s), Duration(p.motion_s),
                   Duration(p.response_s));
  return s;
}

}  // namespace srf::acquire
