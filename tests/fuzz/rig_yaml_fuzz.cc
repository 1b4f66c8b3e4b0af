// Fuzzes the rig file parser (core/rig.h) and the simulator's section of it (sim/sim_config.h).
#include "core/rig.h"
#include "sim/sim_config.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  srf::fuzz::InputFile file(data, size, ".rig.yaml");
  srf::fuzz::Parse([&] {
    const srf::Rig rig = srf::LoadRig(file.path());
    if (rig.sim.IsDefined()) srf::sim::ParseSimConfig(rig);
  });
  return 0;
}
