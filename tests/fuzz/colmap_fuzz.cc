// Fuzzes the COLMAP text model reader (calibrate/colmap.h). The input holds the three files
// cameras.txt, images.txt and points3D.txt separated by a line "@@@".
#include <fstream>

#include "calibrate/colmap.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(srf::fuzz::AsText(data, size));
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("srf-fuzz-colmap-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  size_t begin = 0;
  for (const char* name : {"cameras.txt", "images.txt", "points3D.txt"}) {
    size_t end = text.find("\n@@@\n", begin);
    if (end == std::string::npos) end = text.size();
    std::ofstream(dir / name, std::ios::binary) << text.substr(begin, end - begin);
    begin = std::min(text.size(), end + 5);
  }
  srf::fuzz::Parse([&] { srf::calibrate::ReadColmapText(dir); });
  std::filesystem::remove_all(dir);
  return 0;
}
