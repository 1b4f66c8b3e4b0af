// Fuzzes the surfel PLY reader (scan/surfels_ply.h).
#include "scan/surfels_ply.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  srf::fuzz::InputFile file(data, size, ".surfels.ply");
  srf::fuzz::Parse([&] { srf::ReadSurfelsPly(file.path()); });
  return 0;
}
