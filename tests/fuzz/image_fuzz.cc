// Fuzzes the image readers (core/image.h): OpenEXR and PNG through the project's checks (channel
// set, size limit). The first byte picks the reader.
#include "core/image.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const bool exr = data[0] % 2 == 0;
  srf::fuzz::InputFile file(data + 1, size - 1, exr ? ".exr" : ".png");
  srf::fuzz::Parse([&] {
    if (exr)
      srf::ReadExr(file.path());
    else
      srf::ReadPng(file.path());
  });
  return 0;
}
