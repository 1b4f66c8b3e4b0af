#pragma once
// The Pololu Tic's USB protocol (DESIGN.md 5.1; Pololu's Tic user's guide, "USB command
// encoding" and "Variable reference"). Shared by the driver (hw/tic.cc) and the simulated Tic
// (sim/devices/sim_tic.cc), so both sides speak the same bytes. Every command is a vendor control
// transfer: writes 0x40 with the command in bRequest and a 32-bit argument split as
// wValue = low 16 bits, wIndex = high 16 bits; reads 0xC0 with the variable offset in wIndex.

#include <cstdint>
#include <string>

namespace srf::hw::tic {

inline constexpr uint16_t kVendorId = 0x1FFB;
struct Product {
  uint16_t id;
  const char* name;
};
inline constexpr Product kProducts[] = {{0x00B3, "Tic T825"}, {0x00B5, "Tic T834"},
                                        {0x00BD, "Tic T500"}, {0x00C3, "Tic N825"},
                                        {0x00C9, "Tic T249"}, {0x00CB, "Tic 36v4"}};

inline constexpr uint8_t kRequestOut = 0x40;  // vendor, host to device
inline constexpr uint8_t kRequestIn = 0xC0;   // vendor, device to host

enum Command : uint8_t {
  kSetTargetPosition = 0xE0,
  kSetTargetVelocity = 0xE3,
  kHaltAndSetPosition = 0xEC,
  kHaltAndHold = 0x89,
  kGoHome = 0x97,  // wValue 0: reverse, 1: forward
  kResetCommandTimeout = 0x8C,
  kDeenergize = 0x86,
  kEnergize = 0x85,
  kExitSafeStart = 0x83,
  kEnterSafeStart = 0x8F,
  kSetMaxSpeed = 0xE6,       // microsteps per 10000 s
  kSetStartingSpeed = 0xE5,  // microsteps per 10000 s
  kSetMaxAccel = 0xEA,       // microsteps per second per 100 s
  kSetMaxDecel = 0xE9,       // microsteps per second per 100 s
  kSetStepMode = 0x94,
  kSetCurrentLimit = 0x91,
  kGetVariable = 0xA1,
  kGetVariableAndClearErrors = 0xA2,
};

// Offsets in the variable block (little-endian).
enum Variable : uint16_t {
  kOperationState = 0x00,   // u8
  kMiscFlags1 = 0x01,       // u8
  kErrorStatus = 0x02,      // u16
  kErrorsOccurred = 0x04,   // u32
  kPlanningMode = 0x09,     // u8: 0 off, 1 target position, 2 target velocity
  kTargetPosition = 0x0A,   // i32
  kMaxSpeed = 0x16,         // u32
  kMaxDecel = 0x1A,         // u32
  kMaxAccel = 0x1E,         // u32
  kCurrentPosition = 0x22,  // i32
  kCurrentVelocity = 0x26,  // i32, microsteps per 10000 s
};
// Bytes of the block the driver reads in one transfer (0x00 .. 0x29 covers everything above).
inline constexpr uint16_t kVariableBlockSize = 0x2A;

inline constexpr uint8_t kStateNormal = 10;
inline constexpr uint8_t kStateDeenergized = 2;
inline constexpr uint8_t kStateSoftError = 4;

enum MiscFlag : uint8_t {
  kFlagEnergized = 1 << 0,
  kFlagPositionUncertain = 1 << 1,
  kFlagHomingActive = 1 << 4,
};

enum ErrorBit : uint16_t {
  kErrIntentionallyDeenergized = 1 << 0,
  kErrMotorDriver = 1 << 1,
  kErrLowVin = 1 << 2,
  kErrKillSwitch = 1 << 3,
  kErrRequiredInputInvalid = 1 << 4,
  kErrSerial = 1 << 5,
  kErrCommandTimeout = 1 << 6,
  kErrSafeStartViolation = 1 << 7,
  kErrErrLineHigh = 1 << 8,
};

// The Tic stops the motor when no command arrives for this long.
inline constexpr double kCommandTimeoutS = 1.0;

// "command timeout, safe start violation" for the bits set; "" for none.
std::string ErrorText(uint16_t errors);

}  // namespace srf::hw::tic
