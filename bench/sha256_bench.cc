// SHA-256 throughput of a file, the hand-made scalar implementation that core/fs.cc had
// (tests/core/sha256_reference.h) against OpenSSL's (Sha256File), side by side in one process on
// the same file: every round hashes the file once with each, alternating which goes first, after
// one untimed read that puts the file in the page cache. Writes a results JSON file.
//
//   srf_sha256_bench [--file PATH [--existing]] [--size-mb 1000] [--rounds 3] [--keep]
//                    [--out sha256-bench.json]
//
// Unless --existing, it first writes --file (default /tmp/srf_sha256_bench.bin) with --size-mb
// megabytes (10^6 bytes) of pseudo-random data, and removes it afterwards unless --keep. The exit
// code is 1 when the two digests differ.

#include <chrono>
#include <cstdio>
#include <fstream>
#include <random>
#include <vector>

#include <fmt/format.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/fs.h"
#include "scan/scan_folder.h"
#include "tests/core/sha256_reference.h"

namespace {

// The old Sha256File: 1 MiB reads through an ifstream into the scalar implementation.
std::string ReferenceSha256File(const srf::fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw srf::InputError(path.string(), "", "cannot open the file");
  srf::testing::ReferenceSha256 s;
  std::vector<char> buf(1 << 20);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    s.Update(buf.data(), static_cast<size_t>(in.gcount()));
  }
  return s.FinalHex();
}

template <typename F>
std::pair<std::string, double> Timed(F&& f) {
  const auto t0 = std::chrono::steady_clock::now();
  std::string digest = f();
  return {digest, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()};
}

bool CpuHas(const std::string& flag) {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("flags", 0) == 0)
      return (line + " ").find(" " + flag + " ") != std::string::npos;
  return false;
}

std::string CpuModel() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "?";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"SHA-256 throughput: the old scalar implementation against OpenSSL, on one file"};
  std::string file = "/tmp/srf_sha256_bench.bin", out = "sha256-bench.json";
  bool given = false, keep = false;
  int64_t size_mb = 1000;
  int rounds = 3;
  app.add_option("--file", file, "file to hash (written first unless --existing)");
  app.add_flag("--existing", given, "hash --file as it is, do not write it");
  app.add_option("--size-mb", size_mb, "size of the written file in MB (10^6 bytes)")
      ->check(CLI::PositiveNumber);
  app.add_option("--rounds", rounds, "rounds, each hashing the file with both")
      ->check(CLI::PositiveNumber);
  app.add_option("--out", out, "results JSON file");
  app.add_flag("--keep", keep, "keep the written file");
  CLI11_PARSE(app, argc, argv);
  try {
    if (!given) {
      std::ofstream f(file, std::ios::binary | std::ios::trunc);
      std::mt19937_64 rng(2026);
      std::vector<uint64_t> buf((1 << 20) / 8);
      int64_t left = size_mb * 1000000;
      while (left > 0) {
        for (auto& w : buf) w = rng();
        const int64_t n = std::min<int64_t>(left, int64_t(buf.size() * 8));
        f.write(reinterpret_cast<const char*>(buf.data()), n);
        left -= n;
      }
      if (!f) throw srf::RuntimeError(fmt::format("{}: write failed (disk full?)", file));
    }
    const double bytes = double(srf::fs::file_size(file));
    (void)srf::Sha256File(file);  // untimed: the file into the page cache
    nlohmann::json runs = nlohmann::json::array();
    bool same = true;
    for (int r = 0; r < rounds; ++r) {
      std::pair<std::string, double> old_run, new_run;
      if (r % 2 == 0) {
        old_run = Timed([&] { return ReferenceSha256File(file); });
        new_run = Timed([&] { return srf::Sha256File(file); });
      } else {
        new_run = Timed([&] { return srf::Sha256File(file); });
        old_run = Timed([&] { return ReferenceSha256File(file); });
      }
      same = same && old_run.first == new_run.first;
      const double old_mbs = bytes / 1e6 / old_run.second, new_mbs = bytes / 1e6 / new_run.second;
      std::printf("round %d: old %.1f MB/s (%.2f s), OpenSSL %.1f MB/s (%.2f s), ratio %.2f%s\n",
                  r + 1, old_mbs, old_run.second, new_mbs, new_run.second, new_mbs / old_mbs,
                  old_run.first == new_run.first ? "" : "  DIGESTS DIFFER");
      runs.push_back({{"round", r + 1},
                      {"old_seconds", old_run.second},
                      {"openssl_seconds", new_run.second},
                      {"old_mb_per_s", old_mbs},
                      {"openssl_mb_per_s", new_mbs},
                      {"ratio", new_mbs / old_mbs},
                      {"digest", new_run.first},
                      {"digests_equal", old_run.first == new_run.first}});
    }
    const nlohmann::json results = {{"benchmark", "sha256_file"},     {"file", file},
                                    {"bytes", int64_t(bytes)},        {"cpu", CpuModel()},
                                    {"cpu_sha_ni", CpuHas("sha_ni")}, {"utc", srf::NowUtc()},
                                    {"digests_equal", same},          {"rounds", runs}};
    srf::WriteFileAtomic(out, results.dump(2) + "\n");
    std::printf("cpu %s, sha_ni %s; results in %s\n", CpuModel().c_str(),
                CpuHas("sha_ni") ? "yes" : "no", out.c_str());
    if (!given && !keep) srf::fs::remove(file);
    return same ? 0 : 1;
  } catch (const srf::Error& e) {
    std::fprintf(stderr, "srf_sha256_bench: error: %s\n", e.what());
    return e.ExitCode();
  }
}
