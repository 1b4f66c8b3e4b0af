#include "scan/reflectance_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>

#include <fmt/format.h>

#include "core/check.h"
#include "core/error.h"
#include "scan/bytes.h"
#include "scan/crc32.h"

namespace srf {

static_assert(std::endian::native == std::endian::little,
              "the reflectance file is little-endian and mapped as is");

namespace {

constexpr char kFileMagic[8] = {'S', 'R', 'F', 'R', 'E', 'F', 'L', '\0'};
constexpr char kChunkMagic[4] = {'V', 'I', 'E', 'W'};
constexpr uint64_t kHeaderBytes = 64, kEntryBytes = 32, kChunkHeaderBytes = 64;

// Header field offsets (docs/FORMATS.md).
enum : size_t {
  kHVersion = 8,
  kHHeaderBytes = 12,
  kHViews = 16,
  kHLamps = 20,
  kHBlock = 24,
  kHChannels = 28,
  kHFlags = 32,
  kHTableOffset = 40,
  kHTableBytes = 48,
  kHTableCrc = 56,
  kHHeaderCrc = 60,
};
// View table entry: offset u64, bytes u64, width, height, crc, reserved (u32 each).
// Chunk header: magic[4], view, width, height, blocks_x, blocks_y, stored, reserved (u32),
// sigma_count u64 at 32, half_count u64 at 40, reserved to 64.

uint64_t Align8(uint64_t x) { return (x + 7) & ~uint64_t(7); }

// Offsets of a chunk's arrays relative to its start; false when the sizes overflow.
struct ChunkLayout {
  uint64_t slot, num_components, mean_scale, sigma_offset, half_offset, sigma, halves, end;
};
bool MakeLayout(uint64_t grid, uint64_t stored, uint64_t sigma_count, uint64_t half_count,
                ChunkLayout* out) {
  uint64_t at = kChunkHeaderBytes;
  auto place = [&](uint64_t count, uint64_t size, uint64_t* offset) {
    uint64_t bytes, end;
    if (__builtin_mul_overflow(count, size, &bytes)) return false;
    if (__builtin_add_overflow(at, bytes, &end)) return false;
    if (end > UINT64_MAX - 8) return false;
    *offset = at;
    at = Align8(end);
    return true;
  };
  if (!place(grid, 4, &out->slot) || !place(stored, 2, &out->num_components) ||
      !place(stored, 4, &out->mean_scale) || !place(stored, 4, &out->sigma_offset) ||
      !place(stored, 8, &out->half_offset) || !place(sigma_count, 4, &out->sigma) ||
      !place(half_count, 2, &out->halves))
    return false;
  out->end = at;
  return true;
}

// Whether [offset, offset + bytes) lies inside a file of `size` bytes, without overflow.
bool InFile(uint64_t offset, uint64_t bytes, uint64_t size) {
  return bytes <= size && offset <= size - bytes;
}

}  // namespace

uint64_t ViewChunkBytes(const CompressedView& v) {
  ChunkLayout layout;
  CHECK(
      MakeLayout(v.slot.size(), v.num_components.size(), v.sigma.size(), v.halves.size(), &layout));
  return layout.end;
}

// ---- Writer ----------------------------------------------------------------------------------

struct ReflectanceWriter::Impl {
  AtomicOutput out;
  std::ofstream stream;
  int num_views, num_lamps, block_size;
  uint64_t at = kHeaderBytes;
  std::vector<uint8_t> table;
  int added = 0;
  explicit Impl(fs::path path) : out(std::move(path)) {}
};

ReflectanceWriter::ReflectanceWriter(fs::path path, int num_views, int num_lamps, int block_size)
    : impl_(std::make_unique<Impl>(std::move(path))) {
  CHECK(num_views >= 0 && uint64_t(num_views) <= kMaxReflectanceViews);
  CHECK(num_lamps >= 1 && num_lamps <= kMaxLamps);
  CHECK(block_size >= 1 && block_size <= 64);
  impl_->num_views = num_views;
  impl_->num_lamps = num_lamps;
  impl_->block_size = block_size;
  impl_->table.assign(size_t(num_views) * kEntryBytes, 0);
  impl_->stream.open(impl_->out.temp_path(), std::ios::binary | std::ios::trunc);
  if (!impl_->stream)
    throw RuntimeError(fmt::format("{}: cannot create: {}", impl_->out.temp_path().string(),
                                   std::strerror(errno)));
  const uint8_t zeros[kHeaderBytes] = {};
  impl_->stream.write(reinterpret_cast<const char*>(zeros), kHeaderBytes);
}

ReflectanceWriter::~ReflectanceWriter() = default;

int ReflectanceWriter::num_lamps() const { return impl_->num_lamps; }

std::vector<uint8_t> EncodeViewChunk(const CompressedView& v, int view_index) {
  CHECK(view_index >= 0 && uint64_t(view_index) < kMaxReflectanceViews);
  const uint64_t grid = v.slot.size(), stored = v.num_components.size();
  CHECK(grid == uint64_t(v.blocks_x) * uint64_t(v.blocks_y));
  CHECK(v.mean_scale.size() == stored && v.sigma_offset.size() == stored &&
        v.half_offset.size() == stored);
  ChunkLayout layout;
  CHECK(MakeLayout(grid, stored, v.sigma.size(), v.halves.size(), &layout));

  std::vector<uint8_t> chunk(size_t(layout.end), 0);
  uint8_t* c = chunk.data();
  std::memcpy(c, kChunkMagic, 4);
  StoreBytes<uint32_t>(c + 4, uint32_t(view_index));
  StoreBytes<uint32_t>(c + 8, uint32_t(v.width));
  StoreBytes<uint32_t>(c + 12, uint32_t(v.height));
  StoreBytes<uint32_t>(c + 16, uint32_t(v.blocks_x));
  StoreBytes<uint32_t>(c + 20, uint32_t(v.blocks_y));
  StoreBytes<uint32_t>(c + 24, uint32_t(stored));
  StoreBytes<uint64_t>(c + 32, v.sigma.size());
  StoreBytes<uint64_t>(c + 40, v.halves.size());
  auto copy = [&](uint64_t offset, const auto& vec) {
    if (!vec.empty()) std::memcpy(c + offset, vec.data(), vec.size() * sizeof(vec[0]));
  };
  copy(layout.slot, v.slot);
  copy(layout.num_components, v.num_components);
  copy(layout.mean_scale, v.mean_scale);
  copy(layout.sigma_offset, v.sigma_offset);
  copy(layout.half_offset, v.half_offset);
  copy(layout.sigma, v.sigma);
  copy(layout.halves, v.halves);
  return chunk;
}

void ReflectanceWriter::Add(const CompressedView& v) {
  CHECK(v.lamps == impl_->num_lamps && v.block_size == impl_->block_size);
  AddChunk(EncodeViewChunk(v, impl_->added));
}

void ReflectanceWriter::AddChunk(std::span<const uint8_t> chunk) {
  Impl& w = *impl_;
  CHECK_MSG(w.added < w.num_views, "{} views declared", w.num_views);
  CHECK(chunk.size() >= kChunkHeaderBytes && std::memcmp(chunk.data(), kChunkMagic, 4) == 0);
  CHECK_MSG(LoadBytes<uint32_t>(chunk.data() + 4) == uint32_t(w.added),
            "chunk of view {} added as {}", LoadBytes<uint32_t>(chunk.data() + 4), w.added);
  uint8_t* e = w.table.data() + size_t(w.added) * kEntryBytes;
  StoreBytes<uint64_t>(e, w.at);
  StoreBytes<uint64_t>(e + 8, chunk.size());
  StoreBytes<uint32_t>(e + 16, LoadBytes<uint32_t>(chunk.data() + 8));
  StoreBytes<uint32_t>(e + 20, LoadBytes<uint32_t>(chunk.data() + 12));
  StoreBytes<uint32_t>(e + 24, Crc32(chunk.data(), chunk.size()));
  w.stream.write(reinterpret_cast<const char*>(chunk.data()), std::streamsize(chunk.size()));
  w.at += chunk.size();
  ++w.added;
  if (!w.stream) throw RuntimeError(fmt::format("{}: write failed", w.out.temp_path().string()));
}

void ReflectanceWriter::Commit() {
  Impl& w = *impl_;
  CHECK_MSG(w.added == w.num_views, "{} of {} views added", w.added, w.num_views);
  const uint64_t table_offset = w.at;
  w.stream.write(reinterpret_cast<const char*>(w.table.data()), std::streamsize(w.table.size()));
  uint8_t h[kHeaderBytes] = {};
  std::memcpy(h, kFileMagic, 8);
  StoreBytes<uint32_t>(h + kHVersion, kReflectanceFormatVersion);
  StoreBytes<uint32_t>(h + kHHeaderBytes, uint32_t(kHeaderBytes));
  StoreBytes<uint32_t>(h + kHViews, uint32_t(w.num_views));
  StoreBytes<uint32_t>(h + kHLamps, uint32_t(w.num_lamps));
  StoreBytes<uint32_t>(h + kHBlock, uint32_t(w.block_size));
  StoreBytes<uint32_t>(h + kHChannels, 3);
  StoreBytes<uint32_t>(h + kHFlags, 0);
  StoreBytes<uint64_t>(h + kHTableOffset, table_offset);
  StoreBytes<uint64_t>(h + kHTableBytes, w.table.size());
  StoreBytes<uint32_t>(h + kHTableCrc, Crc32(w.table.data(), w.table.size()));
  StoreBytes<uint32_t>(h + kHHeaderCrc, Crc32(h, kHHeaderCrc));
  w.stream.seekp(0);
  w.stream.write(reinterpret_cast<const char*>(h), kHeaderBytes);
  w.stream.close();
  if (!w.stream) throw RuntimeError(fmt::format("{}: write failed", w.out.temp_path().string()));
  w.out.Commit();
}

void WriteReflectanceFile(const fs::path& path, const std::vector<CompressedView>& views) {
  CHECK(!views.empty());
  ReflectanceWriter writer(path, int(views.size()), views[0].lamps, views[0].block_size);
  for (const CompressedView& v : views) writer.Add(v);
  writer.Commit();
}

// ---- Reader ----------------------------------------------------------------------------------

ReflectanceFile::ReflectanceFile(fs::path path) : path_(std::move(path)) {
  const std::string file = path_.string();
  auto fail = [&](const std::string& field, const std::string& why) {
    throw InputError(file, field, why);
  };
  fd_ = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) fail("", fmt::format("a readable file ({})", std::strerror(errno)));
  struct stat st;
  if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd_);
    fd_ = -1;
    fail("", "a regular file");
  }
  size_ = uint64_t(st.st_size);
  if (size_ < kHeaderBytes) {
    ::close(fd_);
    fd_ = -1;
    fail("header", fmt::format("a 64-byte header; the file has {} bytes (truncated)", size_));
  }
  void* map = ::mmap(nullptr, size_t(size_), PROT_READ, MAP_PRIVATE, fd_, 0);
  if (map == MAP_FAILED) {
    const int err = errno;
    ::close(fd_);
    fd_ = -1;
    fail("", fmt::format("a file that can be memory-mapped ({})", std::strerror(err)));
  }
  data_ = static_cast<const uint8_t*>(map);

  // From here the destructor does not run if we throw: unmap on failure.
  try {
    const uint8_t* h = data_;
    if (std::memcmp(h, kFileMagic, 8) != 0)
      fail("header", "the magic \"SRFREFL\" (not a reflectance file)");
    const uint32_t stored_crc = LoadBytes<uint32_t>(h + kHHeaderCrc), crc = Crc32(h, kHHeaderCrc);
    if (stored_crc != crc)
      fail("header", fmt::format("CRC-32 {:08x}, computed {:08x} (damaged)", stored_crc, crc));
    const uint32_t version = LoadBytes<uint32_t>(h + kHVersion);
    if (version != kReflectanceFormatVersion)
      fail("header", fmt::format("format version {}, got {}", kReflectanceFormatVersion, version));
    if (LoadBytes<uint32_t>(h + kHHeaderBytes) != kHeaderBytes)
      fail("header",
           fmt::format("header_bytes 64, got {}", LoadBytes<uint32_t>(h + kHHeaderBytes)));
    if (LoadBytes<uint32_t>(h + kHChannels) != 3 || LoadBytes<uint32_t>(h + kHFlags) != 0)
      fail("header", "3 channels and flags 0");
    const uint32_t views = LoadBytes<uint32_t>(h + kHViews),
                   lamps = LoadBytes<uint32_t>(h + kHLamps),
                   block = LoadBytes<uint32_t>(h + kHBlock);
    if (views > kMaxReflectanceViews)
      fail("header", fmt::format("at most {} views, got {}", kMaxReflectanceViews, views));
    if (lamps < 1 || lamps > uint32_t(kMaxLamps))
      fail("header", fmt::format("1..{} lamps, got {}", kMaxLamps, lamps));
    if (block < 1 || block > 64) fail("header", fmt::format("a block size 1..64, got {}", block));
    const uint64_t table_offset = LoadBytes<uint64_t>(h + kHTableOffset),
                   table_bytes = LoadBytes<uint64_t>(h + kHTableBytes);
    if (table_bytes != uint64_t(views) * kEntryBytes)
      fail("header", fmt::format("a view table of {} bytes for {} views, got {}",
                                 uint64_t(views) * kEntryBytes, views, table_bytes));
    if (table_offset < kHeaderBytes || table_offset % 8 != 0 ||
        !InFile(table_offset, table_bytes, size_))
      fail("header", fmt::format("a view table inside the file of {} bytes, got offset {} size {} "
                                 "(truncated or corrupt)",
                                 size_, table_offset, table_bytes));
    const uint8_t* t = data_ + table_offset;
    const uint32_t table_crc = LoadBytes<uint32_t>(h + kHTableCrc),
                   table_computed = Crc32(t, size_t(table_bytes));
    if (table_crc != table_computed)
      fail("view table",
           fmt::format("CRC-32 {:08x}, computed {:08x} (damaged)", table_crc, table_computed));
    num_views_ = int(views);
    num_lamps_ = int(lamps);
    block_size_ = int(block);

    entries_.resize(views);
    for (uint32_t i = 0; i < views; ++i) {
      const uint8_t* e = t + size_t(i) * kEntryBytes;
      Entry& en = entries_[i];
      en.offset = LoadBytes<uint64_t>(e);
      en.bytes = LoadBytes<uint64_t>(e + 8);
      en.width = LoadBytes<uint32_t>(e + 16);
      en.height = LoadBytes<uint32_t>(e + 20);
      en.crc = LoadBytes<uint32_t>(e + 24);
      const std::string field = fmt::format("view {}", i);
      if (en.offset < kHeaderBytes || en.offset % 8 != 0 || en.bytes < kChunkHeaderBytes ||
          !InFile(en.offset, en.bytes, size_))
        fail(field, fmt::format("a chunk inside the file of {} bytes, got offset {} size {} "
                                "(truncated or corrupt)",
                                size_, en.offset, en.bytes));
      if (en.width < 1 || en.height < 1 || en.width > uint32_t(kMaxImageSide) ||
          en.height > uint32_t(kMaxImageSide))
        fail(field, fmt::format("an image size of 1..{} per side, got {}x{}", kMaxImageSide,
                                en.width, en.height));
    }
  } catch (...) {
    ::munmap(const_cast<uint8_t*>(data_), size_t(size_));
    ::close(fd_);
    data_ = nullptr;
    fd_ = -1;
    throw;
  }
  views_.resize(size_t(num_views_));
  once_ = std::make_unique<std::once_flag[]>(size_t(num_views_));
}

ReflectanceFile::~ReflectanceFile() {
  if (data_) ::munmap(const_cast<uint8_t*>(data_), size_t(size_));
  if (fd_ >= 0) ::close(fd_);
}

void ReflectanceFile::VerifyView(int i) const {
  const Entry& en = entries_[size_t(i)];
  const std::string file = path_.string(), field = fmt::format("view {}", i);
  auto fail = [&](const std::string& why) { throw InputError(file, field, why); };
  const uint8_t* c = data_ + en.offset;
  const uint32_t crc = Crc32(c, size_t(en.bytes));
  if (crc != en.crc) fail(fmt::format("CRC-32 {:08x}, computed {:08x} (damaged)", en.crc, crc));
  if (std::memcmp(c, kChunkMagic, 4) != 0) fail("the chunk magic \"VIEW\"");
  if (LoadBytes<uint32_t>(c + 4) != uint32_t(i))
    fail(fmt::format("the chunk of view {}, got view {}", i, LoadBytes<uint32_t>(c + 4)));
  const uint32_t w = LoadBytes<uint32_t>(c + 8), h = LoadBytes<uint32_t>(c + 12);
  if (w != en.width || h != en.height)
    fail(fmt::format("the size {}x{} of the view table, got {}x{}", en.width, en.height, w, h));
  const uint64_t B = uint64_t(block_size_);
  const uint64_t bx = LoadBytes<uint32_t>(c + 16), by = LoadBytes<uint32_t>(c + 20);
  if (bx != (w + B - 1) / B || by != (h + B - 1) / B)
    fail(fmt::format("{}x{} blocks of {} pixels for {}x{}, got {}x{}", (w + B - 1) / B,
                     (h + B - 1) / B, B, w, h, bx, by));
  const uint64_t grid = bx * by, stored = LoadBytes<uint32_t>(c + 24);
  const uint64_t sigma_count = LoadBytes<uint64_t>(c + 32),
                 half_count = LoadBytes<uint64_t>(c + 40);
  if (stored > grid) fail(fmt::format("at most {} stored blocks, got {}", grid, stored));
  // Bound the counts by the chunk before any arithmetic on them.
  if (sigma_count > en.bytes / 4 || half_count > en.bytes / 2)
    fail(fmt::format("array sizes that fit the chunk of {} bytes, got {} sigmas and {} halves",
                     en.bytes, sigma_count, half_count));
  ChunkLayout layout;
  if (!MakeLayout(grid, stored, sigma_count, half_count, &layout) || layout.end != en.bytes)
    fail(fmt::format("a chunk of {} bytes for its array sizes, got {}", layout.end, en.bytes));

  ReflectanceView v;
  v.width_ = int(w);
  v.height_ = int(h);
  v.lamps_ = num_lamps_;
  v.block_size_ = block_size_;
  v.blocks_x_ = int(bx);
  v.blocks_y_ = int(by);
  v.stored_ = int64_t(stored);
  // Every array starts 8-aligned in an 8-aligned chunk of a page-aligned mapping.
  v.slot_ = reinterpret_cast<const int32_t*>(c + layout.slot);
  v.num_components_ = reinterpret_cast<const uint16_t*>(c + layout.num_components);
  v.mean_scale_ = reinterpret_cast<const float*>(c + layout.mean_scale);
  v.sigma_offset_ = reinterpret_cast<const uint32_t*>(c + layout.sigma_offset);
  v.half_offset_ = reinterpret_cast<const uint64_t*>(c + layout.half_offset);
  v.sigma_ = reinterpret_cast<const float*>(c + layout.sigma);
  v.halves_ = reinterpret_cast<const uint16_t*>(c + layout.halves);

  // Slots: the stored blocks numbered 0, 1, ... in raster order, each once.
  int64_t next = 0;
  for (uint64_t g = 0; g < grid; ++g) {
    const int32_t s = v.slot_[g];
    if (s == -1) continue;
    if (s != next)
      fail(fmt::format("block {} numbered {} (stored blocks in raster order), got {}", g, next, s));
    ++next;
  }
  if (uint64_t(next) != stored)
    fail(fmt::format("{} stored blocks in the grid, got {}", stored, next));
  // Per block: K within the model's limit and offsets that tile the data arrays exactly.
  const uint64_t n = B * B * 3, L = uint64_t(num_lamps_);
  const uint64_t kmax = std::min(L - 1, n);
  uint64_t sigma_at = 0, half_at = 0;
  for (uint64_t b = 0; b < stored; ++b) {
    const uint64_t K = v.num_components_[b];
    if (K > kmax) fail(fmt::format("block {}: at most {} components, got {}", b, kmax, K));
    if (v.sigma_offset_[b] != sigma_at || v.half_offset_[b] != half_at)
      fail(fmt::format("block {}: data at sigma {} half {}, got {} {}", b, sigma_at, half_at,
                       v.sigma_offset_[b], v.half_offset_[b]));
    const float scale = v.mean_scale_[b];
    if (!(std::isfinite(scale) && scale >= 0))
      fail(fmt::format("block {}: a finite mean scale >= 0, got {}", b, scale));
    sigma_at += K;
    half_at += n + (L + n) * K;  // K <= 4095, n <= 12288: no overflow
    if (sigma_at > sigma_count || half_at > half_count)
      fail(fmt::format("block {}: data inside the arrays ({} sigmas, {} halves)", b, sigma_count,
                       half_count));
  }
  if (sigma_at != sigma_count || half_at != half_count)
    fail(fmt::format("arrays of {} sigmas and {} halves for its blocks, got {} and {}", sigma_at,
                     half_at, sigma_count, half_count));
  for (uint64_t k = 0; k < sigma_count; ++k)
    if (!(std::isfinite(v.sigma_[k]) && v.sigma_[k] >= 0))
      fail(fmt::format("sigma {}: finite and >= 0, got {}", k, v.sigma_[k]));
  v.data_bytes_ = sigma_count * sizeof(float) + half_count * sizeof(uint16_t);
  views_[size_t(i)] = v;
}

const ReflectanceView& ReflectanceFile::View(int i) const {
  if (i < 0 || i >= num_views_)
    throw InputError(path_.string(), "views",
                     fmt::format("a view in 0..{}, asked for {}", num_views_ - 1, i));
  std::call_once(once_[size_t(i)], [&] { VerifyView(i); });
  return views_[size_t(i)];
}

void ReflectanceFile::VerifyAll() const {
  // One view's pages at a time: a checked chunk's pages are given back (MADV_DONTNEED drops the
  // pages of a private read-only map; a later read faults them in from the file again), so the
  // check of a 1 GB file holds about one chunk, not the file. The range given back starts up to
  // 2 MB before the chunk: a fault maps the cached pages of its whole aligned fault-around window
  // (mm/memory.c, do_fault_around; fault_around_bytes, 64 KB by default and at most a page
  // table's 2 MB), so the first read of a chunk maps the previous chunk's last pages again; given
  // back only from the chunk's start, 56 KB a view stayed (24 MB at 432 views).
  const auto page = uintptr_t(::sysconf(_SC_PAGESIZE));
  constexpr uint64_t kFaultAroundMax = uint64_t(2) << 20;
  for (int i = 0; i < num_views_; ++i) {
    View(i);
    const Entry& en = entries_[size_t(i)];
    const uint8_t* chunk = data_ + en.offset;
    const uint8_t* from = data_ + (en.offset > kFaultAroundMax ? en.offset - kFaultAroundMax : 0);
    const uint8_t* begin = from - reinterpret_cast<uintptr_t>(from) % page;  // page-aligned
    ::madvise(const_cast<uint8_t*>(begin), size_t(chunk + en.bytes - begin), MADV_DONTNEED);
  }
}

// ---- Decoding --------------------------------------------------------------------------------

int32_t ReflectanceView::Slot(int bx, int by) const {
  CHECK(bx >= 0 && bx < blocks_x_ && by >= 0 && by < blocks_y_);
  return slot_[size_t(by) * blocks_x_ + bx];
}

PcaBlock ReflectanceView::Block(int32_t slot) const {
  CHECK(slot >= 0 && slot < stored_);
  PcaBlock b;
  b.num_components = num_components_[slot];
  b.samples = block_size_ * block_size_ * 3;
  b.mean_scale = mean_scale_[slot];
  b.sigma = sigma_ + sigma_offset_[slot];
  b.mean = halves_ + half_offset_[slot];
  b.u = b.mean + b.samples;
  b.e = b.u + size_t(lamps_) * b.num_components;
  return b;
}

void ReflectanceView::CheckWeights(std::span<const LampWeight> weights) const {
  for (const LampWeight& w : weights) CHECK_MSG(w.lamp >= 0 && w.lamp < lamps_, "lamp {}", w.lamp);
}

bool ReflectanceView::Lookup(int x, int y, std::span<const LampWeight> weights, float* rgb) const {
  CHECK_MSG(x >= 0 && x < width_ && y >= 0 && y < height_, "pixel ({}, {})", x, y);
  CheckWeights(weights);
  const int B = block_size_;
  const int32_t slot = slot_[size_t(y / B) * blocks_x_ + x / B];
  if (slot < 0) {
    rgb[0] = rgb[1] = rgb[2] = 0;
    return false;
  }
  const PcaBlock b = Block(slot);
  double a[kMaxLamps];
  const double mf = FoldWeights(b, weights, a);
  EvalPixel(b, mf, a, (y % B) * B + x % B, rgb);
  return true;
}

bool ReflectanceView::DecodeBlock(int bx, int by, std::span<const LampWeight> weights,
                                  float* out) const {
  CheckWeights(weights);
  const int32_t slot = Slot(bx, by);
  const int n = block_size_ * block_size_ * 3;
  if (slot < 0) {
    std::fill(out, out + n, 0.f);
    return false;
  }
  const PcaBlock b = Block(slot);
  double a[kMaxLamps];
  const double mf = FoldWeights(b, weights, a);
  EvalBlock(b, mf, a, out);
  return true;
}

}  // namespace srf
