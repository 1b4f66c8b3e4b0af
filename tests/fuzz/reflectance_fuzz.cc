// Fuzzes the reflectance file reader (scan/reflectance_file.h): the header and view table at
// open, every view's chunk on first use, and one lookup per view under two lamps.
#include "scan/reflectance_file.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  srf::fuzz::InputFile file(data, size, ".srfr");
  srf::fuzz::Parse([&] {
    srf::ReflectanceFile f(file.path());
    for (int i = 0; i < f.num_views() && i < 64; ++i) {
      const srf::ReflectanceView& v = f.View(i);
      const srf::LampWeight w[] = {{0, 0.5f}, {f.num_lamps() - 1, 0.5f}};
      float rgb[3];
      v.Lookup(0, 0, w, rgb);
      v.Lookup(3, 5, w, rgb);
    }
  });
  return 0;
}
