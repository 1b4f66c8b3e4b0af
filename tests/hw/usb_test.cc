// libusb for real, in its "no Tic attached" path (this kernel has no USB devices to offer).

#include <gtest/gtest.h>

#include "core/error.h"
#include "hw/usb_libusb.h"

namespace srf::hw {
namespace {

bool AnyTicAttached() {
  try {
    return !ListTicUsb().empty();
  } catch (const DeviceError&) {
    return false;  // libusb cannot even start: certainly none
  }
}

TEST(Libusb, NoTicNamesWhatWasLookedForAndWhatToCheck) {
  if (AnyTicAttached()) GTEST_SKIP() << "a Tic is attached";
  try {
    OpenTicUsb("00123456");
    FAIL() << "opened a Tic that is not there";
  } catch (const DeviceError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("vendor 0x1FFB"), std::string::npos) << msg;
    EXPECT_NE(msg.find("0x00B3 Tic T825"), std::string::npos) << msg;
    EXPECT_NE(msg.find("serial number 00123456"), std::string::npos) << msg;
    EXPECT_NE(msg.find("udev rule in docs/HARDWARE.md"), std::string::npos) << msg;
    std::printf("%s\n", msg.c_str());
  }
}

}  // namespace
}  // namespace srf::hw
