#pragma once
// What `srf hw list` and `srf hw check` do, as library calls the CLI prints.

#include <memory>
#include <string>
#include <vector>

#include "core/rig.h"
#include "hw/clock.h"
#include "hw/devices.h"

namespace srf::hw {

// One back end's discovery: what it found, or why it could not look.
struct BackendListing {
  std::string backend;               // "aravis cameras", "tic controllers (libusb)", ...
  std::vector<std::string> devices;  // one line each
  std::string problem;               // "" when the search itself worked
  std::string looked_for;            // what the search was for, and what to check if empty
};
std::vector<BackendListing> ListBackends();

struct CheckOptions {
  double move_deg = 2;  // each axis moves this far and back
  double move_timeout_s = 30;
  double blink_s = 0.2;                    // each lamp stays on this long
  double exposures_us[2] = {5000, 20000};  // clamped to the camera's and the rig's range
  double grab_timeout_s = 5;
  double trigger_pulse_s = 0.001;
};

struct CheckRow {
  std::string device;  // "cam0", "turntable", "lamp2"
  std::string check;   // "open", "move +2 deg and back", "grab 5000 us", ...
  bool pass = false;
  std::string detail;  // figures, or the error's message
};

// Opens every device of the rig through the registry and exercises it; never throws for a
// device failure (it becomes a failed row).
std::vector<CheckRow> CheckRig(const Rig& rig, DeviceRegistry& registry,
                               const CheckOptions& options, std::shared_ptr<Clock> clock);

}  // namespace srf::hw
