// Fuzzes the warp stack parser (core/warp.h) and evaluates what it accepts: a stack the parser
// accepts must evaluate, with its Jacobian, at any time (before, between and after its keys).
#include <Eigen/Core>

#include "core/warp.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  srf::fuzz::Parse([&] {
    const srf::WarpStack stack =
        srf::LoadWarpStackFromString(std::string(srf::fuzz::AsText(data, size)), "fuzz.yaml");
    for (double t : {-1.0, 0.0, 0.37, 5.0}) {
      const srf::Warp warp = stack.At(t);
      (void)warp.Evaluate(Eigen::Vector3d(0.01, -0.02, 0.05));
      (void)warp.Jacobian(Eigen::Vector3d(-0.03, 0.02, 0.1));
    }
  });
  return 0;
}
