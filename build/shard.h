#pragma once
// The sharded part of `srf build` (docs/CLUSTER.md): PCA compression, one view at a time, split
// over N processes that share the scan folder. Shard I/N compresses the views v with v % N == I
// and writes, per view, a part file holding the view's chunk exactly as the reflectance file
// stores it (scan/reflectance_file.h EncodeViewChunk) and the view's PcaViewStats; when all of
// its views are written it writes its marker. The build-reflectance step of a later `srf build`
// adds the chunks of current parts to the file in view order (and compresses any view without
// one, or with `require_parts` fails naming the missing shards), so the merged file is byte for
// byte the single-process file, whatever order the shards finished in and however often one ran.
//
//   srf/parts/vVVVVV.srfv          one view's part (docs/FORMATS.md, "srf/parts/")
//   srf/parts/shard-I-of-N.json    shard I's marker: its views and their keys
//
// A part is current when its key, the SHA-256 of the compression's options and of the digests of
// the view's inputs (its HDR images under every lamp and its mask), equals the key computed from
// the files now: a part made before an option or an image changed is never merged.
//
// Shards take no scan lock and never write scan.json, so they run beside each other and beside
// the hull and surfel steps of the same scan; every part and marker is written atomically.

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "build/pca.h"
#include "core/fs.h"
#include "core/shard.h"

namespace srf::build {

inline constexpr uint32_t kViewPartFormatVersion = 1;

struct ViewPart {
  int view = 0, num_views = 0, lamps = 0, block_size = 0;
  Shard shard;
  std::string key;             // 64 hex digits
  std::vector<uint8_t> chunk;  // empty when only the header was read
  PcaViewStats stats;
};

// The key of view `view`'s compression: `input_digests` maps each input's path relative to the
// scan to its SHA-256 ("missing" for an absent file).
std::string ViewPartKey(const PcaOptions& options, int view, int num_views,
                        const std::map<std::string, std::string>& input_digests);

// Writes the part atomically.
void WriteViewPart(const fs::path& path, const ViewPart& part);
// Reads and checks a part (header CRC, sizes, chunk and statistics CRCs); with header_only the
// chunk and statistics are not read. InputError naming the file when it is damaged.
ViewPart ReadViewPart(const fs::path& path, bool header_only = false);

nlohmann::json PcaViewStatsToJson(const PcaViewStats& s);
PcaViewStats PcaViewStatsFromJson(const nlohmann::json& j);

// The shards of a sharded compression that have not finished, read from srf/parts/: the shard
// count comes from the markers and parts present (nullopt when there are none, or when they
// disagree: then `problem` says so). A shard is missing when its marker is absent or names a
// view whose part is absent or damaged.
struct ShardProgress {
  int shards = 0;
  std::vector<int> finished;                // shard indices
  std::map<int, std::vector<int>> missing;  // shard index -> its views without an intact part
  std::string problem;                      // "" or why the parts cannot be read as one run
};
std::optional<ShardProgress> ReadShardProgress(const fs::path& scan_root, int num_views);

}  // namespace srf::build
