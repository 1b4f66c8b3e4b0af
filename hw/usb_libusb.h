#pragma once
// The real USB control-transfer transport for Pololu Tic controllers, over libusb-1.0.
// A Tic is found by vendor 0x1FFB and one of the Tic product ids (hw/tic_protocol.h), and
// optionally its serial number. Access needs the udev rule in docs/HARDWARE.md.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "hw/usb.h"

namespace srf::hw {

struct TicUsbInfo {
  std::string product;  // "Tic T825"
  uint16_t product_id = 0;
  std::string serial;  // "" when the descriptor could not be read (permission)
  int bus = 0, address = 0;
  std::string problem;  // why it could not be opened, "" when it could
};

// The Tics attached now. Throws DeviceError when libusb cannot start or list devices (as here,
// where the kernel has no USB stack), saying what was looked for and what to check.
std::vector<TicUsbInfo> ListTicUsb();

// Opens the Tic with this serial number (empty: the only one attached) and claims its
// interface 0. Throws DeviceError naming what was looked for when none or several match.
std::unique_ptr<UsbControlTransport> OpenTicUsb(const std::string& serial);

// The search a message names: "Pololu Tic (USB vendor 0x1FFB, product 0x00B3 T825, ...)".
std::string TicSearchDescription(const std::string& serial);

}  // namespace srf::hw
