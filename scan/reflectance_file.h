#pragma once
// The reflectance file of a scan (srf/reflectance.srfr): every view's PCA-compressed reflectance
// images (the build stage's compression, build/pca.h), one chunk per view, read through a memory
// map. docs/FORMATS.md, section "srf/ reflectance file", gives the byte layout.
//
// Safety: every size and offset of the header, the view table and a chunk header is checked
// against the file size (with overflow-checked arithmetic) before it is used, and every chunk
// carries a CRC-32 (scan/crc32.h) verified before its first use. A truncated, bit-flipped or
// hostile file is an InputError naming the file, the chunk ("header", "view table", "view 3")
// and the reason; never an out-of-bounds read or an allocation sized by the file.
//
// Random access: opening reads the header and the view table only. A view's chunk is verified
// (CRC and structure) on the first View(i), so looking at one block of one view touches that
// view's chunk and nothing else of the file.
//
//   ReflectanceFile file(scan.Path(layout::kReflectance));
//   const ReflectanceView& v = file.View(3);
//   LampWeight w[] = {{12, 0.7f}, {13, 0.3f}};
//   float rgb[3];
//   v.Lookup(x, y, w, rgb);     // false (rgb = 0) outside the stored blocks
//
// For the renderer's access pattern (many pixels of one block, then the next) fold the weights
// once per block with FoldWeights (scan/pca_block.h) and call EvalPixel per pixel.

#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include "core/fs.h"
#include "scan/pca_block.h"

namespace srf {

inline constexpr uint32_t kReflectanceFormatVersion = 1;
// Largest view count the file (and so the compressor) accepts.
inline constexpr uint64_t kMaxReflectanceViews = uint64_t(1) << 24;

// Bytes of a view's chunk in the file (chunk header and all arrays).
uint64_t ViewChunkBytes(const CompressedView& view);

// View `view_index`'s chunk, byte for byte as the writer puts it into the file (its CRC-32 goes
// into the view table). A sharded build writes these into part files (build/shard.h) and the
// merge adds them with AddChunk, so the merged file is the single-process file.
std::vector<uint8_t> EncodeViewChunk(const CompressedView& view, int view_index);

// Writes views 0 .. num_views-1 in order to a temporary file beside `path`; Commit() adds the
// view table and header and renames it into place (core/fs.h AtomicOutput). Without Commit()
// nothing appears under `path`.
class ReflectanceWriter {
 public:
  ReflectanceWriter(fs::path path, int num_views, int num_lamps, int block_size);
  ~ReflectanceWriter();
  ReflectanceWriter(const ReflectanceWriter&) = delete;
  ReflectanceWriter& operator=(const ReflectanceWriter&) = delete;

  // The view must match the file's lamp count and block size (CHECK: a caller bug).
  void Add(const CompressedView& view);
  // A chunk from EncodeViewChunk of the next view (its index must be the number of views added;
  // CHECK). The caller checks lamps and block size against the file's.
  void AddChunk(std::span<const uint8_t> chunk);
  void Commit();
  int num_lamps() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

void WriteReflectanceFile(const fs::path& path, const std::vector<CompressedView>& views);

// One verified view chunk inside a mapped file; valid while its ReflectanceFile lives.
class ReflectanceView {
 public:
  int width() const { return width_; }
  int height() const { return height_; }
  int lamps() const { return lamps_; }
  int block_size() const { return block_size_; }
  int blocks_x() const { return blocks_x_; }
  int blocks_y() const { return blocks_y_; }
  int64_t stored_blocks() const { return stored_; }
  // Bytes of the stored blocks' PCA data (sigmas and halves).
  uint64_t data_bytes() const { return data_bytes_; }

  // The stored-block index of grid block (bx, by), -1 when not stored (outside the silhouette).
  int32_t Slot(int bx, int by) const;
  PcaBlock Block(int32_t slot) const;

  // RGB of pixel (x, y) under lamp weights, in one pass over the block's components. Returns
  // false and rgb = 0 when the pixel's block is not stored. Lamp indices must be < lamps() and
  // (x, y) inside the image (CHECK).
  bool Lookup(int x, int y, std::span<const LampWeight> weights, float* rgb) const;
  // All B*B*3 samples of grid block (bx, by) (pixel-major RGB, padding beyond the image edge
  // included) under lamp weights; false and zeros when not stored.
  bool DecodeBlock(int bx, int by, std::span<const LampWeight> weights, float* out) const;

 private:
  friend class ReflectanceFile;
  int width_ = 0, height_ = 0, lamps_ = 0, block_size_ = 0, blocks_x_ = 0, blocks_y_ = 0;
  int64_t stored_ = 0;
  uint64_t data_bytes_ = 0;
  const int32_t* slot_ = nullptr;
  const uint16_t* num_components_ = nullptr;
  const float* mean_scale_ = nullptr;
  const uint32_t* sigma_offset_ = nullptr;
  const uint64_t* half_offset_ = nullptr;
  const float* sigma_ = nullptr;
  const uint16_t* halves_ = nullptr;
  void CheckWeights(std::span<const LampWeight> weights) const;
};

class ReflectanceFile {
 public:
  // Maps the file and checks the header and the view table; throws InputError.
  explicit ReflectanceFile(fs::path path);
  ~ReflectanceFile();
  ReflectanceFile(const ReflectanceFile&) = delete;
  ReflectanceFile& operator=(const ReflectanceFile&) = delete;

  const fs::path& path() const { return path_; }
  uint64_t file_bytes() const { return size_; }
  int num_views() const { return num_views_; }
  int num_lamps() const { return num_lamps_; }
  int block_size() const { return block_size_; }

  // Verifies view i's chunk on first use (thread-safe; InputError when it is damaged, again on
  // every later call) and returns its handle. i out of range is an InputError too.
  const ReflectanceView& View(int i) const;
  // Verifies every chunk (srf verify): every view checked as View(i) does, its pages given back
  // after its check (the resident memory of a check of the whole file is about one view's chunk).
  void VerifyAll() const;

 private:
  struct Entry {
    uint64_t offset = 0, bytes = 0;
    uint32_t width = 0, height = 0, crc = 0;
  };
  void VerifyView(int i) const;

  fs::path path_;
  int fd_ = -1;
  const uint8_t* data_ = nullptr;
  uint64_t size_ = 0;
  int num_views_ = 0, num_lamps_ = 0, block_size_ = 0;
  std::vector<Entry> entries_;
  mutable std::vector<ReflectanceView> views_;
  mutable std::unique_ptr<std::once_flag[]> once_;
};

}  // namespace srf
