// Fuzzes the surfel PLY reader (core/surfels.h).
#include "core/surfels.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  srf::fuzz::InputFile file(data, size, ".surfels.ply");
  srf::fuzz::Parse([&] { srf::ReadSurfelsPly(file.path()); });
  return 0;
}
