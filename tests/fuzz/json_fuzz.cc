// Fuzzes the JSON readers of the scan folder: calib/rig.json (core/calibrated_rig.h) and
// response/<camera>.json (acquire/hdr.h). The first byte picks the reader.
#include "acquire/hdr.h"
#include "core/calibrated_rig.h"
#include "scan/layout.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string text(srf::fuzz::AsText(data + 1, size - 1));
  srf::fuzz::Parse([&] {
    if (data[0] % 2 == 0)
      srf::CalibratedRigFromJson(text, srf::layout::kCalibratedRig);
    else
      srf::acquire::ResponseFromJson(text, srf::layout::Response("cam0"));
  });
  return 0;
}
