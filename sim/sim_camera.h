#pragma once
// A simulated camera behind hw::Camera (hw/camera.h). When triggered it takes the shared world
// state (table and arm angles, lamps, backlight, object present) at that instant, renders the
// radiance the true rig's camera sees (SimWorld, which caches the traced view so later lamps only
// re-shade) and passes it through the sensor model with the current exposure and gain.
//
// Timing: a frame triggered at t0 is ready at t0 + exposure + readout_s (the rig's value), on
// the given hw::Clock (a VirtualClock unless sim.realtime). Grab waits for it, or throws
// TimeoutError when it will not be ready within the timeout. Free run starts the next exposure
// when the previous one ends. A hardware-trigger camera is triggered by its GPIO line, which
// calls HardwareTrigger().
//
// Faults (sim.faults, sim.random_faults) are keyed by the camera's exposure number, counted from
// 0 for every exposure it starts: timeout (Grab gets no answer), drop (the frame is lost: free
// run delivers the next one with Frame::retries = 1, a triggered camera times out), corrupt
// (a band of rows is filled with garbage), late (the frame is held back until the camera's next
// exposure has started, then delivered ahead of it). The frame id is the exposure number, as a
// GigE Vision block_id counts every frame the camera makes, delivered or not.
//
// As the driver, the camera keeps the hw::Camera contract: PrepareTrigger discards frames
// already delivered and counts the trigger, Grab discards frames older than the latest trigger
// (hw::FrameSequence) and counts them in Frame::late.
//
// Auto modes (sim.camera_auto, default on, as many cameras ship): ExposureAuto and GainAuto
// start Continuous. SFNC 2.x ExposureAuto Continuous: "exposure duration is constantly adapted
// by the device"; GainAuto likewise for the gain. While on, the camera exposes at its own value,
// which it moves after every frame toward a mean of kAutoTarget of full scale (exposure first,
// the rest by gain), whatever ExposureTime or Gain was written; reading ExposureTime or Gain
// gives the value in use (as cameras report the auto value). TurnAutoOff sets both Off; the
// values stay where the auto loop left them (SFNC: Off, "user controlled using ExposureTime").
//
// With sim.replay_frames (benchmarks of the capture software only, sim/sim_config.h) a frame is
// rendered once per kind and delivered again for every later exposure of that kind.
//
// Noise is seeded per capture unit: a frame's noise depends only on sim.seed, the camera, the
// world state and the settings, so rerunning a capture (or resuming one) gives identical bytes.

#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "core/error.h"
#include "hw/camera.h"
#include "hw/clock.h"
#include "sim/sensor.h"
#include "sim/sim_world.h"
#include "sim/world_state.h"

namespace srf::sim {

class SimCamera : public hw::Camera {
 public:
  SimCamera(std::shared_ptr<SimWorld> world, std::shared_ptr<WorldState> state, int camera,
            std::shared_ptr<hw::Clock> clock);

  hw::CameraInfo Info() const override;
  void SetExposureUs(double exposure_us) override;
  double ExposureUs() override;
  void SetGain(double gain) override;
  double Gain() override;
  void SetPixelFormat(const std::string& format) override;
  void SetRegion(const hw::Region& region) override;
  void SetTriggerMode(hw::TriggerMode mode) override;
  hw::CameraSettings Settings() override;
  void TurnAutoOff() override;
  void StartAcquisition() override;
  void StopAcquisition() override;
  int PrepareTrigger() override;
  void Trigger() override;
  hw::Frame Grab(double timeout_s) override;

  // A rising edge on the camera's trigger line (the simulated GPIO chip calls this).
  void HardwareTrigger();
  // Exposures started so far.
  int64_t ExposureCount() const;

  static constexpr double kGainMaxDb = 24;
  static constexpr double kAutoTarget = 0.45;  // the auto loop's mean level, of full scale

 private:
  struct Pending {
    WorldSnapshot world;
    double start_s;
    hw::CameraSettings settings;
    int64_t number;
  };
  void StartExposure(double start_s);                                       // mu_ held
  bool ExposureAutoOn() const { return settings_.exposure_auto != "Off"; }  // mu_ held
  bool GainAutoOn() const { return settings_.gain_auto != "Off"; }          // mu_ held
  // Whether the front pending frame has arrived by `now` (mu_ held); a late one waits for the
  // next exposure's start.
  bool Arrived(double now) const;
  // The auto loop after a frame at these settings with this mean level (0..1).
  void AdaptAuto(const hw::CameraSettings& used, double mean_level);  // mu_ held
  DeviceError Fail(const std::string& what) const;

  std::shared_ptr<SimWorld> world_;
  std::shared_ptr<WorldState> state_;
  int camera_;
  std::shared_ptr<hw::Clock> clock_;
  const CameraConfig& config_;
  mutable std::mutex mu_;
  hw::CameraSettings settings_;
  PixelFormatInfo format_;
  bool acquiring_ = false;
  std::deque<Pending> pending_;
  int64_t exposures_ = 0;
  double busy_until_s_ = 0;  // free run: when the sensor is free for the next exposure
  double auto_exposure_us_ = 0, auto_gain_ = 0;  // the auto loop's current values
  hw::FrameSequence sequence_;
  std::map<std::string, cv::Mat> replayed_;  // sim.replay_frames: a frame per kind (ReplayKey)
};

// The noise seed of a capture unit: everything that defines the frame (sim.seed, camera, world
// state, exposure, gain), nothing that depends on when it was taken.
uint64_t CaptureUnitSeed(uint64_t seed, int camera, const WorldSnapshot& world, double exposure_us,
                         double gain);

// One simulated camera per camera of the world's rig, sharing the world state and the clock.
std::vector<std::shared_ptr<SimCamera>> MakeSimCameras(std::shared_ptr<SimWorld> world,
                                                       std::shared_ptr<WorldState> state,
                                                       std::shared_ptr<hw::Clock> clock);
// The clock simulated devices run on: the system clock with sim.realtime, else a VirtualClock.
std::shared_ptr<hw::Clock> MakeSimClock(const SimConfig& config);

}  // namespace srf::sim
