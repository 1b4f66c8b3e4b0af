#include "build/shard.h"

#include <cstring>
#include <regex>
#include <set>

#include <fmt/format.h>

#include "core/check.h"
#include "core/error.h"
#include "core/options.h"
#include "scan/bytes.h"
#include "scan/crc32.h"
#include "scan/layout.h"

namespace srf::build {

namespace {

constexpr char kPartMagic[8] = {'S', 'R', 'F', 'P', 'A', 'R', 'T', '\0'};
constexpr size_t kPartHeaderBytes = 128;
constexpr size_t kKeyChars = 64;

// Header fields (docs/FORMATS.md, "srf/parts/"): magic[8]; u32 version, view, num_views, shard,
// shards, lamps, block at 8..36; the key as 64 ASCII hex digits at 36..100; 4 reserved bytes;
// u64 chunk_bytes at 104, u64 stats_bytes at 112, u32 chunk_crc at 120, u32 header_crc at 124
// over bytes 0..124. Then the chunk, the statistics (JSON) and their u32 CRC.
enum : size_t {
  kPVersion = 8,
  kPView = 12,
  kPViews = 16,
  kPShard = 20,
  kPShards = 24,
  kPLamps = 28,
  kPBlock = 32,
  kPKey = 36,  // 64 bytes, to 100
  kPChunkBytes = 104,
  kPStatsBytes = 112,
  kPChunkCrc = 120,
  kPHeaderCrc = 124,
};

}  // namespace

std::string ViewPartKey(const PcaOptions& options, int view, int num_views,
                        const std::map<std::string, std::string>& input_digests) {
  const nlohmann::json doc = {{"format", kViewPartFormatVersion},
                              {"options", OptionsToJson(options)},
                              {"view", view},
                              {"views", num_views},
                              {"inputs", input_digests}};
  return Sha256Hex(doc.dump());
}

nlohmann::json PcaViewStatsToJson(const PcaViewStats& s) {
  return {{"blocks", s.blocks},
          {"stored_blocks", s.stored_blocks},
          {"mean_only_blocks", s.mean_only_blocks},
          {"target_missed_blocks", s.target_missed_blocks},
          {"components", s.components},
          {"max_components", s.max_components},
          {"raw_bytes", s.raw_bytes},
          {"stored_raw_bytes", s.stored_raw_bytes},
          {"compressed_bytes", s.compressed_bytes},
          {"worst_block_error", s.worst_block_error},
          {"mean_block_error", s.mean_block_error},
          {"mask_sse", s.mask_sse},
          {"mask_samples", s.mask_samples},
          {"peak", s.peak}};
}

PcaViewStats PcaViewStatsFromJson(const nlohmann::json& j) {
  PcaViewStats s;
  s.blocks = j.at("blocks").get<int64_t>();
  s.stored_blocks = j.at("stored_blocks").get<int64_t>();
  s.mean_only_blocks = j.at("mean_only_blocks").get<int64_t>();
  s.target_missed_blocks = j.at("target_missed_blocks").get<int64_t>();
  s.components = j.at("components").get<int64_t>();
  s.max_components = j.at("max_components").get<int>();
  s.raw_bytes = j.at("raw_bytes").get<double>();
  s.stored_raw_bytes = j.at("stored_raw_bytes").get<double>();
  s.compressed_bytes = j.at("compressed_bytes").get<double>();
  s.worst_block_error = j.at("worst_block_error").get<double>();
  s.mean_block_error = j.at("mean_block_error").get<double>();
  s.mask_sse = j.at("mask_sse").get<double>();
  s.mask_samples = j.at("mask_samples").get<double>();
  s.peak = j.at("peak").get<double>();
  return s;
}

void WriteViewPart(const fs::path& path, const ViewPart& p) {
  CHECK(p.key.size() == kKeyChars);
  const std::string stats = PcaViewStatsToJson(p.stats).dump();
  std::string bytes(kPartHeaderBytes, '\0');
  char* h = bytes.data();
  std::memcpy(h, kPartMagic, 8);
  StoreBytes<uint32_t>(h + kPVersion, kViewPartFormatVersion);
  StoreBytes<uint32_t>(h + kPView, uint32_t(p.view));
  StoreBytes<uint32_t>(h + kPViews, uint32_t(p.num_views));
  StoreBytes<uint32_t>(h + kPShard, uint32_t(p.shard.index));
  StoreBytes<uint32_t>(h + kPShards, uint32_t(p.shard.count));
  StoreBytes<uint32_t>(h + kPLamps, uint32_t(p.lamps));
  StoreBytes<uint32_t>(h + kPBlock, uint32_t(p.block_size));
  std::memcpy(h + kPKey, p.key.data(), kKeyChars);
  StoreBytes<uint64_t>(h + kPChunkBytes, p.chunk.size());
  StoreBytes<uint64_t>(h + kPStatsBytes, stats.size());
  StoreBytes<uint32_t>(h + kPChunkCrc, Crc32(p.chunk.data(), p.chunk.size()));
  StoreBytes<uint32_t>(h + kPHeaderCrc, Crc32(h, kPHeaderCrc));
  bytes.append(reinterpret_cast<const char*>(p.chunk.data()), p.chunk.size());
  bytes += stats;
  char crc[4];
  StoreBytes<uint32_t>(crc, Crc32(stats.data(), stats.size()));
  bytes.append(crc, 4);
  fs::create_directories(path.parent_path());
  WriteFileAtomic(path, bytes);
}

ViewPart ReadViewPart(const fs::path& path, bool header_only) {
  const std::string file = path.string();
  std::string bytes;
  if (header_only) {
    std::FILE* f = std::fopen(file.c_str(), "rb");
    if (!f) throw InputError(file, "", "a readable part file");
    bytes.resize(kPartHeaderBytes);
    bytes.resize(std::fread(bytes.data(), 1, kPartHeaderBytes, f));
    std::fclose(f);
  } else {
    bytes = ReadFile(path);
  }
  if (bytes.size() < kPartHeaderBytes)
    throw InputError(file, "header", fmt::format("a {}-byte header (truncated)", kPartHeaderBytes));
  const char* h = bytes.data();
  if (std::memcmp(h, kPartMagic, 8) != 0)
    throw InputError(file, "header", "the magic \"SRFPART\" (not a view part)");
  if (LoadBytes<uint32_t>(h + kPHeaderCrc) != Crc32(h, kPHeaderCrc))
    throw InputError(file, "header", "a header whose CRC-32 matches (damaged)");
  if (LoadBytes<uint32_t>(h + kPVersion) != kViewPartFormatVersion)
    throw InputError(file, "version",
                     fmt::format("format version {}, got {}", kViewPartFormatVersion,
                                 LoadBytes<uint32_t>(h + kPVersion)));
  ViewPart p;
  p.view = int(LoadBytes<uint32_t>(h + kPView));
  p.num_views = int(LoadBytes<uint32_t>(h + kPViews));
  p.shard.index = int(LoadBytes<uint32_t>(h + kPShard));
  p.shard.count = int(LoadBytes<uint32_t>(h + kPShards));
  p.lamps = int(LoadBytes<uint32_t>(h + kPLamps));
  p.block_size = int(LoadBytes<uint32_t>(h + kPBlock));
  p.key.assign(h + kPKey, kKeyChars);
  const auto chunk_bytes = LoadBytes<uint64_t>(h + kPChunkBytes);
  const auto stats_bytes = LoadBytes<uint64_t>(h + kPStatsBytes);
  if (p.num_views < 1 || p.view >= p.num_views || p.shard.count < 1 ||
      p.shard.index >= p.shard.count || p.view % p.shard.count != p.shard.index)
    throw InputError(file, "header", "a view of its shard, inside the scan's views (damaged)");
  if (header_only) return p;
  if (chunk_bytes > bytes.size() || stats_bytes > bytes.size() ||
      kPartHeaderBytes + chunk_bytes + stats_bytes + 4 != bytes.size())
    throw InputError(file, "size",
                     fmt::format("{} bytes from its header's sizes, the file has {} (truncated)",
                                 kPartHeaderBytes + chunk_bytes + stats_bytes + 4, bytes.size()));
  const char* c = h + kPartHeaderBytes;
  if (Crc32(c, chunk_bytes) != LoadBytes<uint32_t>(h + kPChunkCrc))
    throw InputError(file, "chunk", "a chunk whose CRC-32 matches (damaged)");
  const char* st = c + chunk_bytes;
  if (Crc32(st, stats_bytes) != LoadBytes<uint32_t>(st + stats_bytes))
    throw InputError(file, "stats", "statistics whose CRC-32 matches (damaged)");
  p.chunk.assign(reinterpret_cast<const uint8_t*>(c), reinterpret_cast<const uint8_t*>(st));
  try {
    p.stats = PcaViewStatsFromJson(nlohmann::json::parse(std::string_view(st, stats_bytes)));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(file, "stats", fmt::format("the view's statistics as JSON ({})", e.what()));
  }
  return p;
}

std::optional<ShardProgress> ReadShardProgress(const fs::path& scan_root, int num_views) {
  const fs::path dir = scan_root / layout::kParts;
  if (!fs::is_directory(dir)) return std::nullopt;
  static const std::regex marker_name(R"(shard-(\d+)-of-(\d+)\.json)");
  static const std::regex part_name(R"(v\d{6}\.srfv)");
  std::map<int, nlohmann::json> markers;
  std::map<int, bool> intact;  // view -> part present and readable
  std::set<int> counts;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    std::smatch m;
    if (std::regex_match(name, m, marker_name)) {
      const int index = std::stoi(m[1]), count = std::stoi(m[2]);
      counts.insert(count);
      try {
        markers[index] = nlohmann::json::parse(ReadFile(entry.path()));
      } catch (const std::exception&) {
        markers[index] = nullptr;
      }
    } else if (std::regex_match(name, part_name)) {
      try {
        const ViewPart p = ReadViewPart(entry.path());
        counts.insert(p.shard.count);
        intact[p.view] = p.num_views == num_views;
      } catch (const InputError&) {
        intact[std::stoi(name.substr(1, 6))] = false;
      }
    }
  }
  if (counts.empty()) return std::nullopt;
  ShardProgress progress;
  if (counts.size() > 1) {
    progress.problem = fmt::format(
        "parts of runs with {} different shard counts (remove {} and "
        "rerun the shards)",
        counts.size(), layout::kParts);
    return progress;
  }
  progress.shards = *counts.begin();
  for (int i = 0; i < progress.shards; ++i) {
    Shard s{i, progress.shards};
    std::vector<int> missing;
    for (int v : s.Items(0, num_views))
      if (!intact.count(v) || !intact[v]) missing.push_back(v);
    auto it = markers.find(i);
    const bool marked = it != markers.end() && it->second.is_object();
    if (marked && missing.empty())
      progress.finished.push_back(i);
    else
      progress.missing[i] = missing;
  }
  return progress;
}

}  // namespace srf::build
