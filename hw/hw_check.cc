#include "hw/hw_check.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>

#include <fmt/format.h>
#include <opencv2/core.hpp>

#include "core/error.h"
#include "core/log.h"
#include "hw/aravis_camera.h"
#include "hw/gpio_gpiod.h"
#include "hw/usb_libusb.h"

namespace srf::hw {
namespace {

// Runs one check, turning an exception into a failed row. Returns whether it passed.
bool Run(std::vector<CheckRow>* rows, const std::string& device, const std::string& check,
         const std::function<std::string()>& body) {
  CheckRow row{device, check, false, ""};
  const auto t0 = std::chrono::steady_clock::now();
  try {
    row.detail = body();
    row.pass = true;
  } catch (const std::exception& e) {
    row.detail = e.what();
  }
  spdlog::debug("hw check: {} {}: {} in {:.3f} s: {}", device, check, row.pass ? "pass" : "FAIL",
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
                row.detail);
  rows->push_back(row);
  return row.pass;
}

void CheckCamera(const CameraConfig& config, DeviceRegistry& registry, const CheckOptions& o,
                 std::shared_ptr<Clock> clock, std::vector<CheckRow>* rows) {
  std::unique_ptr<Camera> cam;
  if (!Run(rows, config.id, "open", [&] {
        cam = registry.OpenCamera(config);  // auto modes turned off there
        const CameraInfo i = cam->Info();
        const CameraSettings s = cam->Settings();
        return fmt::format("{} {} #{} ({}), sensor {}x{}, ExposureAuto {}, GainAuto {}", i.vendor,
                           i.model, i.serial, i.backend, i.sensor_width, i.sensor_height,
                           s.exposure_auto.empty() ? "absent" : s.exposure_auto,
                           s.gain_auto.empty() ? "absent" : s.gain_auto);
      }))
    return;
  // As the capture sets the camera up (acquire/capture.cc): the rig's pixel format, the trigger
  // it will use.
  if (!Run(rows, config.id, fmt::format("pixel format {}", config.pixel_format), [&] {
        cam->SetPixelFormat(config.pixel_format);
        const std::string got = cam->Settings().pixel_format;
        if (got != config.pixel_format)
          throw DeviceError(config.id, fmt::format("pixel format reads back {}", got));
        return fmt::format("set, read back {}", got);
      }))
    return;
  std::unique_ptr<TriggerLine> line;
  const CameraInfo info = cam->Info();
  const double lo = std::max(config.exposure_min_us, info.exposure_min_us);
  // A back end that does not know its range reports 0 for the maximum: use the rig's alone.
  const double hi = info.exposure_max_us > 0
                        ? std::min(config.exposure_max_us, info.exposure_max_us)
                        : config.exposure_max_us;
  const std::string trigger_check =
      config.trigger
          ? fmt::format("hardware trigger {}:{} -> {} {}", config.trigger->chip,
                        config.trigger->offset, config.trigger_source, config.trigger_activation)
          : std::string("software trigger");
  if (!Run(rows, config.id, trigger_check, [&] {
        if (config.trigger)
          line = std::make_unique<TriggerLine>(
              registry.OpenLine(*config.trigger, "srf:trigger:" + config.id), clock);
        cam->SetTriggerMode(config.trigger ? TriggerMode::kHardware : TriggerMode::kSoftware);
        cam->StartAcquisition();
        return std::string("armed");
      }))
    return;
  for (double want : o.exposures_us) {
    const double e = std::clamp(want, lo, std::max(lo, hi));
    Run(rows, config.id, fmt::format("grab at {:.0f} us", e), [&] {
      cam->SetExposureUs(e);
      const int stale = cam->PrepareTrigger();
      if (line)
        line->Pulse(o.trigger_pulse_s);
      else
        cam->Trigger();
      const Frame f = cam->Grab(o.grab_timeout_s);
      const cv::Scalar mean = cv::mean(f.image);
      return fmt::format("{}x{} frame {}, exposure read back {:.1f} us, mean {:.1f}{}",
                         f.image.cols, f.image.rows, f.frame_id, f.settings.exposure_us, mean[0],
                         stale + f.late ? fmt::format(", {} late frames discarded", stale + f.late)
                                        : std::string());
    });
  }
  try {
    cam->StopAcquisition();
  } catch (const std::exception&) {
  }
}

void CheckAxis(const std::string& id, const AxisConfig& config, DeviceRegistry& registry,
               const CheckOptions& o, Clock& clock, std::vector<CheckRow>* rows) {
  std::unique_ptr<StepperAxis> axis;
  if (!Run(rows, id, "open, energize", [&] {
        axis = registry.OpenAxis(id, config);
        const AxisState s = axis->State();
        return fmt::format("at {:.3f} deg, {}, step mode 1/{} as the rig says, {}, errors: {}",
                           s.position_deg, s.energized ? "energized" : "not energized",
                           s.microsteps, s.on_host_loss,
                           s.error_text.empty() ? "none" : s.error_text);
      }))
    return;
  // A capture homes an axis with a switch before its first move; so does the check.
  if (config.home_switch && !Run(rows, id, "home to the switch", [&] {
        const double t0 = clock.Now();
        axis->Home(o.move_timeout_s);
        const AxisState s = axis->State();
        return fmt::format("homed in {:.2f} s, at {:.3f} deg{}", clock.Now() - t0, s.position_deg,
                           s.position_uncertain ? " (position still uncertain)" : "");
      }))
    return;
  Run(rows, id, fmt::format("move {:+g} deg and back", o.move_deg), [&] {
    const double start = axis->State().position_deg;
    const double t0 = clock.Now();
    axis->MoveTo(start + o.move_deg, config.speed_deg_s, config.accel_deg_s2);
    axis->WaitUntilThere(config.tolerance_deg, o.move_timeout_s);
    const double out = axis->State().position_deg;
    axis->MoveTo(start, config.speed_deg_s, config.accel_deg_s2);
    axis->WaitUntilThere(config.tolerance_deg, o.move_timeout_s);
    const double back = axis->State().position_deg;
    return fmt::format("reached {:.3f} deg, back at {:.3f} deg, {:.2f} s", out, back,
                       clock.Now() - t0);
  });
  try {
    axis->Deenergize();
  } catch (const std::exception&) {
  }
}

void CheckLine(const std::string& id, const GpioLineConfig& line, DeviceRegistry& registry,
               const CheckOptions& o, Clock& clock, std::vector<CheckRow>* rows) {
  Run(rows, id, fmt::format("blink {}:{}", line.chip, line.offset), [&] {
    std::vector<LampBank::Lamp> one;
    one.push_back({id, registry.OpenLine(line, "srf:check:" + id)});
    LampBank bank(std::move(one));  // off again however this ends
    bank.Set(0, true);
    const bool on = bank.IsOn(0);
    clock.SleepFor(o.blink_s);
    bank.Set(0, false);
    const bool off = !bank.IsOn(0);
    if (!on || !off)
      throw DeviceError(id, fmt::format("line read back {} after on, {} after off", on, !off));
    return fmt::format("on {:.2f} s, read back on and off", o.blink_s);
  });
}

}  // namespace

std::vector<BackendListing> ListBackends() {
  std::vector<BackendListing> out;
  {
    BackendListing l{"aravis cameras",
                     {},
                     "",
                     "GigE Vision cameras on every network interface and USB3 Vision cameras; "
                     "check the cable, the camera's IP address and the interface"};
    try {
      for (const auto& d : ListAravisCameras())
        l.devices.push_back(fmt::format("{}  {} {} serial {} ({} at {})", d.id, d.vendor, d.model,
                                        d.serial, d.protocol, d.address));
    } catch (const std::exception& e) {
      l.problem = e.what();
    }
    out.push_back(l);
  }
  {
    BackendListing l{"tic controllers (libusb)",
                     {},
                     "",
                     TicSearchDescription("") +
                         "; check the cable, `lsusb -d 1ffb:` and the udev rule in "
                         "docs/HARDWARE.md"};
    try {
      for (const auto& t : ListTicUsb())
        l.devices.push_back(fmt::format("{} #{} on bus {} address {}{}", t.product,
                                        t.serial.empty() ? "?" : t.serial, t.bus, t.address,
                                        t.problem.empty() ? "" : ": " + t.problem));
    } catch (const std::exception& e) {
      l.problem = e.what();
    }
    out.push_back(l);
  }
  {
    BackendListing l{"gpio chips (libgpiod)",
                     {},
                     "",
                     "/dev/gpiochip*; the kernel needs CONFIG_GPIO_CDEV and the user access "
                     "(docs/HARDWARE.md)"};
    try {
      for (const auto& c : ListGpiodChips())
        l.devices.push_back(fmt::format("{} [{}] {} lines", c.name, c.label, c.num_lines));
    } catch (const std::exception& e) {
      l.problem = e.what();
    }
    out.push_back(l);
  }
  return out;
}

std::vector<CheckRow> CheckRig(const Rig& rig, DeviceRegistry& registry,
                               const CheckOptions& options, std::shared_ptr<Clock> clock) {
  std::vector<CheckRow> rows;
  CheckAxis("turntable", rig.turntable, registry, options, *clock, &rows);
  if (rig.lamp_arm) CheckAxis("lamp_arm", *rig.lamp_arm, registry, options, *clock, &rows);
  for (const auto& l : rig.lamps) CheckLine(l.id, l.line, registry, options, *clock, &rows);
  if (rig.backlight) CheckLine("backlight", *rig.backlight, registry, options, *clock, &rows);
  for (const auto& c : rig.cameras) {
    if (c.trigger)
      Run(&rows, c.id, fmt::format("trigger pulse {}:{}", c.trigger->chip, c.trigger->offset), [&] {
        TriggerLine t(registry.OpenLine(*c.trigger, "srf:trigger:" + c.id), clock);
        const double w = t.Pulse(options.trigger_pulse_s);
        return fmt::format("asked {:.3f} ms, measured {:.3f} ms", options.trigger_pulse_s * 1e3,
                           w * 1e3);
      });
    CheckCamera(c, registry, options, clock, &rows);
  }
  return rows;
}

}  // namespace srf::hw
