#pragma once
// A simulated camera served through the real GigE Vision path: an in-process
// Aravis fake GigE Vision camera (arv_gv_fake_camera_new) whose image generator is replaced
// (arv_fake_camera_set_fill_pattern) by the simulator, so a GigE Vision client (the Aravis back
// end in hw/) receives the simulated scene over real GVCP/GVSP traffic on loopback.
//
// Each frame renders what rig camera `camera` sees in the current world state, through the
// sensor model (the rig camera's bit depth), at the exposure the client set (ExposureTimeAbs, us)
// and with the fake's integer GainRaw read as dB. The fake streams Mono8 (default), Mono16, RGB8,
// RGB16 (added to Aravis's GenICam description of the fake, which lacks it) and the four Bayer 8
// formats; its Width and Height should be set by the client to the rig camera's size (a larger
// buffer is padded with black). Noise is seeded per capture unit as in SimCamera, so a frame is
// the one SimCamera gives for the same world state and settings. A software trigger is answered
// within 5 ms (the fake looks for one at 200 Hz). One fake per address (two fakes on one address
// answer each other's discovery): several fakes need several local addresses, e.g. 127.0.0.1..N on
// the loopback of a private network namespace (tests/acquire/private_loopback.h).
//
// Auto modes: ExposureAuto (added to the description, register 0x140) and GainAuto (Aravis's,
// register 0x114) start Continuous when sim.camera_auto (the default), as many cameras ship;
// while on, the fake exposes at its own values, moved after every frame toward a mean of 45% of
// full scale, and writes them to ExposureTimeAbs and GainRaw (SFNC: the features read back the
// values in use). Not simulated here, with the reason: late frames (the fake answers GVCP and
// streams GVSP from one thread, arvgvfakecamera.c _thread, so holding a frame back past the next
// trigger would also hold back that trigger; SimCamera simulates them) and line padding
// (arv_fake_camera_fill_buffer sets the buffer's x_padding to 0 and the payload to Width x
// Height x bits per pixel, and 0.8 has no call to change either).

#include <atomic>
#include <memory>
#include <string>

#include "sim/sim_world.h"
#include "sim/world_state.h"

namespace srf::sim {

class GvFakeCamera {
 public:
  // Starts the fake on `interface_address` (e.g. "127.0.0.1") with `serial`; throws
  // DeviceError when it cannot start (address in use, no such interface).
  GvFakeCamera(std::shared_ptr<SimWorld> world, std::shared_ptr<WorldState> state, int camera,
               const std::string& interface_address, const std::string& serial);
  ~GvFakeCamera();
  GvFakeCamera(const GvFakeCamera&) = delete;
  GvFakeCamera& operator=(const GvFakeCamera&) = delete;

  const std::string& serial() const { return serial_; }
  int64_t FramesServed() const { return frames_; }

  struct Context;

 private:
  std::string serial_;
  std::unique_ptr<Context> context_;
  void* fake_ = nullptr;  // ArvGvFakeCamera*
  std::atomic<int64_t> frames_{0};
};

}  // namespace srf::sim
