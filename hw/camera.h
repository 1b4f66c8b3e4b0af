#pragma once
// A camera of the rig. Back ends: Aravis (GigE Vision, USB3 Vision) and the
// simulator. Every call that talks to the device has a timeout; every failure throws
// DeviceError (or its TimeoutError) naming the camera.
//
// Capture with a software trigger:
//   cam->SetTriggerMode(TriggerMode::kSoftware);
//   cam->SetExposureUs(1000);           // the device may round; ExposureUs() reads it back
//   cam->StartAcquisition();
//   cam->PrepareTrigger();              // drains late frames of earlier triggers
//   cam->Trigger();
//   Frame f = cam->Grab(/*timeout_s=*/2.0);  // f.settings: what the device actually applied
// With a hardware trigger, a GPIO trigger line (hw/gpio.h) is pulsed instead of Trigger().
//
// Cameras as they ship: many come with ExposureAuto and GainAuto Continuous (GenICam SFNC,
// AcquisitionControl.ExposureAuto and AnalogControl.GainAuto), which would silently replace a
// bracket's exposures by the camera's own. DeviceRegistry::OpenCamera turns both Off on every
// back end (TurnAutoOff) and refuses a camera whose auto mode reads back as anything but Off.
//
// Late frames: a frame of an earlier trigger that arrives after the next trigger (a slow
// transfer, a re-sent frame, a frame the previous Grab gave up on) must not be taken for the new
// one. PrepareTrigger, called before every trigger (software or hardware), discards the frames
// already waiting and counts the trigger; Grab then discards frames whose frame id (GigE Vision
// block id, USB3 Vision block id: one per exposure, increasing) is older than the trigger's.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace srf::hw {

enum class TriggerMode { kFreeRun, kSoftware, kHardware };

struct Region {
  int x = 0, y = 0, width = 0, height = 0;
};

// Settings as read back from the device.
struct CameraSettings {
  double exposure_us = 0;
  double gain = 0;           // device units (dB, or GainRaw on cameras without Gain)
  std::string pixel_format;  // GenICam name: Mono8, Mono16, RGB8, BayerRG8, ...
  Region region;
  TriggerMode trigger = TriggerMode::kFreeRun;
  // SFNC ExposureAuto and GainAuto as read back: "Off", "Once", "Continuous", or empty where the
  // camera has no such feature.
  std::string exposure_auto, gain_auto;
};

struct CameraInfo {
  std::string id;  // the rig's camera id
  std::string vendor, model, serial, backend;
  int sensor_width = 0, sensor_height = 0;
  double exposure_min_us = 0, exposure_max_us = 0;
  double gain_min = 0, gain_max = 0;
  std::vector<std::string> pixel_formats;
};

struct Frame {
  // CV_8U or CV_16U; 1 channel (mono, or raw Bayer before debayering) or 3 channels in BGR order
  // (OpenCV's). Bayer formats are delivered debayered to BGR by the back end.
  cv::Mat image;
  uint64_t frame_id = 0;
  double timestamp_s = 0;   // device timestamp
  CameraSettings settings;  // applied for this frame
  int retries = 0;          // incomplete frames discarded before this one
  int late = 0;             // frames of earlier triggers discarded before this one
};

// Tells the frame of the latest trigger from late frames of earlier ones by frame id, the
// device's counter of exposures (GigE Vision 1.x block_id: 16 bits, 0 never used, so it goes
// from 65535 to 1; GigE Vision 2 and USB3 Vision: 64 bits; Aravis hands it out as
// arv_buffer_get_frame_id). The first frame after Start() ties frame ids to triggers; each
// accepted frame renews the tie. A camera that missed a trigger (a pulse it did not see) would
// make every later frame look late: a Grab that discarded a late frame and then timed out calls
// Resync(), which takes the newest frame seen as the reference, so one retry mends it.
class FrameSequence {
 public:
  void Start() { *this = FrameSequence(); }
  void Arm() { ++armed_since_; }
  // Whether `frame_id` is the frame of the latest trigger (it becomes the reference) or of an
  // earlier one. A frame newer than expected (a trigger the camera saw twice) is accepted.
  bool IsCurrent(uint64_t frame_id) {
    const int64_t u = Unwrap(frame_id);
    if (have_reference_ && u < accepted_ + armed_since_) return false;
    have_reference_ = true;
    accepted_ = u;
    armed_since_ = 0;
    return true;
  }
  void Resync() {
    accepted_ = newest_;
    armed_since_ = 0;
  }

 private:
  // Frame ids on one line: a 16-bit id that drops by more than half its range has wrapped.
  int64_t Unwrap(uint64_t id) {
    if (!seen_) {
      seen_ = true;
      last_raw_ = id;
      newest_ = int64_t(id);
      return newest_;
    }
    int64_t delta = int64_t(id) - int64_t(last_raw_);
    if (id <= 0xFFFF && last_raw_ <= 0xFFFF) {
      if (delta < -0x8000) delta += 0xFFFF;  // 65535 -> 1 is one step
      if (delta > 0x8000) delta -= 0xFFFF;
    }
    const int64_t u = newest_ + delta;
    if (delta > 0) {
      last_raw_ = id;
      newest_ = u;
    }
    return u;
  }
  bool seen_ = false, have_reference_ = false;
  uint64_t last_raw_ = 0;
  int64_t newest_ = 0;       // the newest frame seen, unwrapped
  int64_t accepted_ = 0;     // the last accepted frame, unwrapped
  int64_t armed_since_ = 0;  // triggers armed after it
};

class Camera {
 public:
  virtual ~Camera() = default;
  virtual CameraInfo Info() const = 0;

  virtual void SetExposureUs(double exposure_us) = 0;
  virtual double ExposureUs() = 0;
  virtual void SetGain(double gain) = 0;
  virtual double Gain() = 0;
  virtual void SetPixelFormat(const std::string& format) = 0;
  virtual void SetRegion(const Region& region) = 0;
  virtual void SetTriggerMode(TriggerMode mode) = 0;
  virtual CameraSettings Settings() = 0;
  // Sets ExposureAuto and GainAuto Off where the camera has them and reads them back; throws
  // DeviceError naming the feature when one stays on.
  virtual void TurnAutoOff() = 0;

  virtual void StartAcquisition() = 0;
  virtual void StopAcquisition() = 0;
  // Before every trigger: discards the frames already delivered (late frames of earlier
  // triggers) and counts the trigger for Grab's frame id check. Returns the frames discarded.
  virtual int PrepareTrigger() = 0;
  // Sends a software trigger (TriggerMode::kSoftware).
  virtual void Trigger() = 0;
  // The next complete frame of the latest trigger (late ones are discarded and counted in
  // Frame::late), or TimeoutError after timeout_s.
  virtual Frame Grab(double timeout_s) = 0;
};

}  // namespace srf::hw
