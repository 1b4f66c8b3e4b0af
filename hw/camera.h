#pragma once
// A camera of the rig (DESIGN.md 5.1). Back ends: Aravis (GigE Vision, USB3 Vision) and the
// simulator. Every call that talks to the device has a timeout; every failure throws
// DeviceError (or its TimeoutError) naming the camera.
//
// Capture with a software trigger:
//   cam->SetTriggerMode(TriggerMode::kSoftware);
//   cam->SetExposureUs(1000);           // the device may round; ExposureUs() reads it back
//   cam->StartAcquisition();
//   cam->Trigger();
//   Frame f = cam->Grab(/*timeout_s=*/2.0);  // f.settings: what the device actually applied
// With a hardware trigger, a GPIO trigger line (hw/gpio.h) is pulsed instead of Trigger().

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

  virtual void StartAcquisition() = 0;
  virtual void StopAcquisition() = 0;
  // Sends a software trigger (TriggerMode::kSoftware).
  virtual void Trigger() = 0;
  // The next complete frame, or TimeoutError after timeout_s.
  virtual Frame Grab(double timeout_s) = 0;
};

}  // namespace srf::hw
