// Fuzzes the scene file parser (sim/scene.h): analytic solids, materials, textures, mesh names.
#include "sim/scene.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  srf::fuzz::InputFile file(data, size, ".scene.yaml");
  srf::fuzz::Parse([&] { srf::sim::LoadScene(file.path()); });
  return 0;
}
