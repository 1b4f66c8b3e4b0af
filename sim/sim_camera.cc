#include "sim/sim_camera.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <functional>

#include <fmt/format.h>
#include <opencv2/core.hpp>

#include "core/error.h"
#include "sim/virtual_clock.h"

namespace srf::sim {
namespace {

uint64_t Bits(double v) { return std::bit_cast<uint64_t>(v); }

// The kind of a frame for sim.replay_frames: the settings that make its pixels, what stands on
// the table, the backlight and how many lamps are on (not the angles, nor which lamps).
std::string ReplayKey(const hw::CameraSettings& settings, const PixelFormatInfo& format,
                      const WorldSnapshot& world) {
  return fmt::format("{:x} {:x} {} {} {} {} {}", Bits(settings.exposure_us), Bits(settings.gain),
                     int(format.layout), format.container_bits, int(world.content),
                     world.backlight_on,
                     std::count(world.lamps_on.begin(), world.lamps_on.end(), true));
}

}  // namespace

uint64_t CaptureUnitSeed(uint64_t seed, int camera, const WorldSnapshot& w, double exposure_us,
                         double gain) {
  uint64_t h = MixSeed(seed, uint64_t(camera));
  h = MixSeed(h, Bits(w.table_deg));
  h = MixSeed(h, Bits(w.arm_deg));
  for (size_t i = 0; i < w.lamps_on.size(); ++i) h = MixSeed(h, w.lamps_on[i] ? 2 * i + 1 : 2 * i);
  // Object 2 and empty table 0 as before the table had other content; target and sphere above.
  const uint64_t content = w.content == hw::TableContent::kObject  ? 2
                           : w.content == hw::TableContent::kEmpty ? 0
                                                                   : 4 + uint64_t(w.content);
  h = MixSeed(h, (w.backlight_on ? 1 : 0) | content);
  h = MixSeed(h, Bits(exposure_us));
  return MixSeed(h, Bits(gain));
}

SimCamera::SimCamera(std::shared_ptr<SimWorld> world, std::shared_ptr<WorldState> state, int camera,
                     std::shared_ptr<hw::Clock> clock)
    : world_(std::move(world)),
      state_(std::move(state)),
      camera_(camera),
      clock_(std::move(clock)),
      config_(world_->true_rig().cameras.at(camera)) {
  settings_.pixel_format = config_.pixel_format;
  if (!ParsePixelFormat(settings_.pixel_format, &format_))
    throw Fail(fmt::format("pixel format \"{}\" is not simulated", settings_.pixel_format));
  settings_.exposure_us = std::clamp(10000.0, config_.exposure_min_us, config_.exposure_max_us);
  settings_.region = {0, 0, config_.intrinsics.width, config_.intrinsics.height};
  settings_.trigger = hw::TriggerMode::kSoftware;
  const std::string mode = world_->config().camera_auto ? "Continuous" : "Off";
  settings_.exposure_auto = settings_.gain_auto = mode;
  auto_exposure_us_ = settings_.exposure_us;
  auto_gain_ = settings_.gain;
}

DeviceError SimCamera::Fail(const std::string& what) const { return DeviceError(config_.id, what); }

hw::CameraInfo SimCamera::Info() const {
  hw::CameraInfo info;
  info.id = config_.id;
  info.vendor = "srfkit";
  info.model = "simulated camera";
  info.serial = config_.address.empty() ? config_.id : config_.address;
  info.backend = "sim";
  info.sensor_width = config_.intrinsics.width;
  info.sensor_height = config_.intrinsics.height;
  info.exposure_min_us = config_.exposure_min_us;
  info.exposure_max_us = config_.exposure_max_us;
  info.gain_min = 0;
  info.gain_max = kGainMaxDb;
  info.pixel_formats = {"Mono8",    "Mono16",   "RGB8",     "RGB16",
                        "BayerRG8", "BayerGB8", "BayerGR8", "BayerBG8"};
  return info;
}

void SimCamera::SetExposureUs(double exposure_us) {
  if (!std::isfinite(exposure_us)) throw Fail("exposure must be a finite number");
  std::lock_guard lock(mu_);
  // Like a real camera, clamp to the range and round to the sensor's 1 us line time.
  settings_.exposure_us =
      std::round(std::clamp(exposure_us, config_.exposure_min_us, config_.exposure_max_us));
}

double SimCamera::ExposureUs() {
  std::lock_guard lock(mu_);
  return ExposureAutoOn() ? auto_exposure_us_ : settings_.exposure_us;
}

void SimCamera::SetGain(double gain) {
  if (!std::isfinite(gain)) throw Fail("gain must be a finite number");
  std::lock_guard lock(mu_);
  settings_.gain = std::round(std::clamp(gain, 0.0, kGainMaxDb) * 10) / 10;  // 0.1 dB steps
}

double SimCamera::Gain() {
  std::lock_guard lock(mu_);
  return GainAutoOn() ? auto_gain_ : settings_.gain;
}

void SimCamera::SetPixelFormat(const std::string& format) {
  PixelFormatInfo f;
  if (!ParsePixelFormat(format, &f))
    throw Fail(fmt::format("unsupported pixel format \"{}\"", format));
  std::lock_guard lock(mu_);
  if (acquiring_) throw Fail("the pixel format cannot change while acquiring");
  settings_.pixel_format = format;
  format_ = f;
}

void SimCamera::SetRegion(const hw::Region& r) {
  const int w = config_.intrinsics.width, h = config_.intrinsics.height;
  if (r.x < 0 || r.y < 0 || r.width <= 0 || r.height <= 0 || r.x + r.width > w ||
      r.y + r.height > h)
    throw Fail(fmt::format("region {}x{}+{}+{} is outside the {}x{} sensor", r.width, r.height, r.x,
                           r.y, w, h));
  std::lock_guard lock(mu_);
  if (acquiring_) throw Fail("the region cannot change while acquiring");
  settings_.region = r;
}

void SimCamera::SetTriggerMode(hw::TriggerMode mode) {
  std::lock_guard lock(mu_);
  settings_.trigger = mode;
  pending_.clear();
}

hw::CameraSettings SimCamera::Settings() {
  std::lock_guard lock(mu_);
  hw::CameraSettings s = settings_;
  if (ExposureAutoOn()) s.exposure_us = auto_exposure_us_;
  if (GainAutoOn()) s.gain = auto_gain_;
  return s;
}

void SimCamera::TurnAutoOff() {
  std::lock_guard lock(mu_);
  // SFNC: with ExposureAuto Off the exposure is ExposureTime again, which holds the value the
  // auto loop reached (likewise Gain).
  if (ExposureAutoOn()) settings_.exposure_us = auto_exposure_us_;
  if (GainAutoOn()) settings_.gain = auto_gain_;
  settings_.exposure_auto = settings_.gain_auto = "Off";
}

void SimCamera::AdaptAuto(const hw::CameraSettings& used, double mean_level) {
  if (!ExposureAutoOn() && !GainAutoOn()) return;
  // The brightness factor that brings the mean to the target, at most 8x per frame.
  double factor = std::clamp(kAutoTarget / std::max(mean_level, 1e-4), 0.125, 8.0);
  if (ExposureAutoOn()) {
    const double e = std::round(
        std::clamp(used.exposure_us * factor, config_.exposure_min_us, config_.exposure_max_us));
    factor *= used.exposure_us / e;
    auto_exposure_us_ = e;
  }
  if (GainAutoOn())
    auto_gain_ =
        std::round(std::clamp(used.gain + 20 * std::log10(factor), 0.0, kGainMaxDb) * 10) / 10;
}

void SimCamera::StartAcquisition() {
  std::lock_guard lock(mu_);
  acquiring_ = true;
  busy_until_s_ = clock_->Now();
  sequence_.Start();
}

void SimCamera::StopAcquisition() {
  std::lock_guard lock(mu_);
  acquiring_ = false;
  pending_.clear();
}

int64_t SimCamera::ExposureCount() const {
  std::lock_guard lock(mu_);
  return exposures_;
}

void SimCamera::StartExposure(double start_s) {
  hw::CameraSettings used = settings_;
  if (ExposureAutoOn()) used.exposure_us = auto_exposure_us_;
  if (GainAutoOn()) used.gain = auto_gain_;
  pending_.push_back({state_->Snapshot(), start_s, used, exposures_++});
  busy_until_s_ = start_s + used.exposure_us * 1e-6 + config_.readout_s;
}

bool SimCamera::Arrived(double now) const {
  const Pending& p = pending_.front();
  double ready = p.start_s + p.settings.exposure_us * 1e-6 + config_.readout_s;
  FaultKind fault;
  if (world_->config().FaultAt(config_.id, p.number, &fault) && fault == FaultKind::kLate) {
    if (pending_.size() < 2) return false;
    ready = std::max(ready, pending_[1].start_s);
  }
  return ready <= now;
}

int SimCamera::PrepareTrigger() {
  std::lock_guard lock(mu_);
  if (!acquiring_) throw Fail("PrepareTrigger before StartAcquisition");
  int stale = 0;
  const double now = clock_->Now();
  while (!pending_.empty() && Arrived(now)) {
    FaultKind fault;
    const bool faulty = world_->config().FaultAt(config_.id, pending_.front().number, &fault);
    // A timed-out or dropped frame never reached the host: nothing to discard.
    if (!faulty || (fault != FaultKind::kTimeout && fault != FaultKind::kDrop)) ++stale;
    pending_.pop_front();
  }
  sequence_.Arm();
  return stale;
}

void SimCamera::Trigger() {
  std::lock_guard lock(mu_);
  if (!acquiring_) throw Fail("software trigger before StartAcquisition");
  if (settings_.trigger != hw::TriggerMode::kSoftware)
    throw Fail("software trigger while the trigger mode is not software");
  StartExposure(clock_->Now());
}

void SimCamera::HardwareTrigger() {
  std::lock_guard lock(mu_);
  // A pulse the camera is not armed for is ignored, as by a real camera.
  if (acquiring_ && settings_.trigger == hw::TriggerMode::kHardware) StartExposure(clock_->Now());
}

hw::Frame SimCamera::Grab(double timeout_s) {
  std::unique_lock lock(mu_);
  if (!acquiring_) throw Fail("Grab before StartAcquisition");
  int retries = 0, late = 0;
  // Waits out the timeout and throws; a Grab that discarded a late frame and then got nothing
  // re-ties frame ids to triggers (hw::FrameSequence::Resync).
  auto time_out = [&](const std::string& what) {
    if (late > 0) sequence_.Resync();
    lock.unlock();
    clock_->SleepFor(timeout_s);
    throw TimeoutError(config_.id, what);
  };
  for (;;) {
    if (pending_.empty() && settings_.trigger == hw::TriggerMode::kFreeRun)
      StartExposure(std::max(clock_->Now(), busy_until_s_));
    if (pending_.empty()) time_out(fmt::format("no frame within {:.3f} s (no trigger)", timeout_s));
    const Pending p = pending_.front();
    FaultKind fault;
    const bool faulty = world_->config().FaultAt(config_.id, p.number, &fault);
    if (faulty && fault == FaultKind::kTimeout) {
      pending_.pop_front();
      time_out(fmt::format("no answer within {:.3f} s (injected timeout, exposure {})", timeout_s,
                           p.number));
    }
    double ready = p.start_s + p.settings.exposure_us * 1e-6 + config_.readout_s;
    if (faulty && fault == FaultKind::kLate) {
      if (pending_.size() < 2)
        time_out(
            fmt::format("frame of exposure {} not delivered within {:.3f} s (injected late "
                        "frame: it comes after the next exposure starts)",
                        p.number, timeout_s));
      ready = std::max(ready, pending_[1].start_s);
    }
    const double wait = ready - clock_->Now();
    if (wait > timeout_s)
      time_out(
          fmt::format("frame not ready within {:.3f} s (needs {:.3f} s more)", timeout_s, wait));
    pending_.pop_front();
    if (faulty && fault == FaultKind::kDrop) {
      if (settings_.trigger == hw::TriggerMode::kFreeRun) {
        // The lost frame still took its time; the next one follows it.
        lock.unlock();
        clock_->SleepFor(std::max(0.0, wait));
        lock.lock();
        ++retries;
        continue;
      }
      time_out(fmt::format("frame of exposure {} dropped (injected)", p.number));
    }
    if (!sequence_.IsCurrent(uint64_t(p.number))) {
      // A frame of an earlier trigger: discarded, as the driver must (hw/camera.h).
      ++late;
      lock.unlock();
      clock_->SleepFor(std::max(0.0, wait));
      lock.lock();
      continue;
    }
    const PixelFormatInfo format = format_;
    lock.unlock();
    clock_->SleepFor(std::max(0.0, wait));

    const Sensor s(world_->config().sensor, std::min(config_.bit_depth, format.container_bits));
    const bool replay = world_->config().replay_frames;
    const std::string kind = replay ? ReplayKey(p.settings, format, p.world) : std::string();
    cv::Mat image;
    if (replay) {
      lock.lock();
      if (const auto hit = replayed_.find(kind); hit != replayed_.end())
        image = hit->second.clone();
      lock.unlock();
    }
    if (image.empty()) {
      const Image radiance = world_->Render(camera_, p.world);
      image = s.Expose(radiance, p.settings.exposure_us * 1e-6, p.settings.gain, format,
                       CaptureUnitSeed(world_->config().seed, camera_, p.world,
                                       p.settings.exposure_us, p.settings.gain));
      if (replay) {
        lock.lock();
        replayed_.emplace(kind, image.clone());
        lock.unlock();
      }
    }
    if (faulty && fault == FaultKind::kCorrupt) {
      // A band of garbage rows where a corrupted packet landed, different per exposure.
      const int rows = std::max(1, image.rows / 8);
      const int y0 = int(MixSeed(p.number, 77) % uint64_t(image.rows - rows + 1));
      cv::Mat band = image.rowRange(y0, y0 + rows);
      cv::randu(band, cv::Scalar::all(0), cv::Scalar::all(s.MaxDn()));
    }
    const hw::Region& r = p.settings.region;
    hw::Frame frame;
    frame.image = image(cv::Rect(r.x, r.y, r.width, r.height)).clone();
    frame.frame_id = uint64_t(p.number);
    frame.timestamp_s = ready;
    frame.settings = p.settings;
    frame.retries = retries;
    frame.late = late;
    const cv::Scalar mean = cv::mean(frame.image);
    double level = 0;
    for (int k = 0; k < frame.image.channels(); ++k) level += mean[k];
    level /= frame.image.channels() * double(s.MaxDn());
    lock.lock();
    AdaptAuto(p.settings, level);
    return frame;
  }
}

std::vector<std::shared_ptr<SimCamera>> MakeSimCameras(std::shared_ptr<SimWorld> world,
                                                       std::shared_ptr<WorldState> state,
                                                       std::shared_ptr<hw::Clock> clock) {
  std::vector<std::shared_ptr<SimCamera>> cams;
  for (size_t c = 0; c < world->true_rig().cameras.size(); ++c)
    cams.push_back(std::make_shared<SimCamera>(world, state, int(c), clock));
  return cams;
}

std::shared_ptr<hw::Clock> MakeSimClock(const SimConfig& config) {
  if (config.realtime) return hw::SystemClock();
  return std::make_shared<VirtualClock>();
}

}  // namespace srf::sim
