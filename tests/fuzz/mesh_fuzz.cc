// Fuzzes the simulator's mesh readers (sim/mesh_io.h): PLY (ASCII and binary), OFF and OBJ. The
// first byte picks the format, the rest is the file.
#include "sim/mesh_io.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string_view text = srf::fuzz::AsText(data + 1, size - 1);
  srf::fuzz::Parse([&] {
    switch (data[0] % 3) {
      case 0:
        srf::sim::ParsePly(text, "fuzz.ply");
        break;
      case 1:
        srf::sim::ParseOff(text, "fuzz.off");
        break;
      default:
        srf::sim::ParseObj(text, "fuzz.obj");
        break;
    }
  });
  return 0;
}
