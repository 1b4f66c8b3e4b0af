// Fuzzes the scan folder's own records (scan/scan_folder.h, scan/digest_cache.h), which a user
// can edit or damage: the first byte picks the file the rest becomes in a scratch scan folder.
//   0: .digests.json, loaded and used for the folder's one image
//   1: listings/acquire.sha256, read for a record of output folder "hdr/"
//   2: scan.json, opened, then every record's listing read and its output count taken
#include <unistd.h>

#include <cstdio>
#include <string>
#include <system_error>

#include <nlohmann/json.hpp>

#include "scan/digest_cache.h"
#include "scan/layout.h"
#include "scan/scan_folder.h"
#include "tests/fuzz/fuzz_input.h"

namespace {

// A scratch scan with one file below hdr/, made once per process and removed at its exit.
struct Scratch {
  srf::fs::path root;
  ~Scratch() {
    std::error_code ec;
    srf::fs::remove_all(root, ec);
  }
};

const srf::fs::path& ScratchScan() {
  static const Scratch scratch{[] {
    const srf::fs::path dir =
        srf::fs::exists("/dev/shm") ? "/dev/shm" : srf::fs::temp_directory_path();
    srf::fs::path r = dir / ("srf-fuzz-scan-" + std::to_string(getpid()));
    srf::fs::remove_all(r);
    srf::fs::create_directories(r / "hdr" / "cam0");
    srf::fs::create_directories(r / srf::layout::kListings);
    FILE* f = std::fopen((r / "hdr/cam0/s000_a00_l00.exr").c_str(), "wb");
    if (f == nullptr) std::abort();
    std::fputs("image", f);
    std::fclose(f);
    return r;
  }()};
  return scratch.root;
}

void Write(const srf::fs::path& path, const uint8_t* data, size_t size) {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const srf::fs::path& root = ScratchScan();
  const int which = data[0] % 3;
  if (which == 0) {
    Write(root / srf::layout::kDigestCache, data + 1, size - 1);
    srf::fuzz::Parse([&] {
      srf::DigestCache cache = srf::DigestCache::Load(root);
      (void)cache.Digest(root, {"hdr/cam0/s000_a00_l00.exr", "hdr/none.exr"});
    });
  } else if (which == 1) {
    static const std::string manifest =
        R"({"format": "srfkit-scan", "format_version": 3, "stages": []})";
    Write(root / srf::layout::kManifest, reinterpret_cast<const uint8_t*>(manifest.data()),
          manifest.size());
    Write(root / srf::layout::Listing("acquire"), data + 1, size - 1);
    const nlohmann::json record = {
        {"stage", "acquire"},
        {"outputs", {{"hdr/", std::string(64, 'a')}, {"journal.jsonl", "missing"}}}};
    srf::fuzz::Parse([&] { (void)srf::ScanFolder::Open(root).ReadListing(record); });
  } else {
    Write(root / srf::layout::kManifest, data + 1, size - 1);
    srf::fuzz::Parse([&] {
      const srf::ScanFolder scan = srf::ScanFolder::Open(root);
      for (const nlohmann::json* rec : scan.StagesInPipelineOrder()) {
        (void)srf::OutputFiles(*rec);
        (void)scan.ReadListing(*rec);
      }
    });
  }
  return 0;
}
