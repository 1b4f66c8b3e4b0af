#pragma once
// Deferred, sorted shading (paper section V-C, Table II). Every reflectance lookup
// of a frame is one shading operation: the target surfel, the view and lamp of the reflectance
// image, the look-up position in that view (pixels, OpenCV centres) and an RGB weight (the ULR
// view weight × the lamp weight × the light's colour and attenuation, eq. 11). Operations are
// collected in large batches and executed together:
//
//   colour[surfel] += weight ⊙ bilinear(image(view, lamp), x, y)
//
// The reflectance image is never decoded whole: a lookup reads the decoded 8×8 blocks of its
// bilinear taps from a small cache of blocks per thread (direct-mapped on (view, block, lamp);
// a miss decodes the block under that one lamp, scan/pca_block.h). Sorted order (kSorted) sorts
// a batch by view (counting sort), then inside each view by one 64-bit word per operation,
// (block · lamps + lamp) << 32 | index, with an LSD radix sort over the key's bits (std::sort for
// short runs), so each block is decoded about once per batch and the
// cache can stay small, as the paper found; kNaive executes in the order the operations were made
// (surfel by surfel), the paper's baseline, through the same cache.
//
// Taps outside the image are clamped to its edge; taps in a block the file does not store (outside
// the silhouette) are left out and the remaining taps renormalised; an operation with no stored
// tap adds nothing and is counted (unstored).
//
// Work is split in contiguous ranges of the executed order, one per thread, each accumulating into
// its own colour buffer, summed in thread order: the result is identical run to run for a thread
// count, and sorted and naive orders agree to float rounding.
//
//   Shader shader(file, {});
//   shader.Execute(&ops, first_surfel, end_surfel, &colours);   // adds into colours

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "scan/reflectance_file.h"

namespace srf::render {

// Table II of the paper. 28 bytes.
struct ShadingOp {
  int32_t surfel = 0;
  uint16_t view = 0;
  uint16_t lamp = 0;
  float x = 0, y = 0;  // look-up position in the view, pixels
  float weight[3] = {0, 0, 0};
};

enum class ShadingOrder { kSorted, kNaive };

struct ShadingOptions {
  int cache_blocks = 256;  // decoded blocks per thread (a power of two)
  ShadingOrder order = ShadingOrder::kSorted;
  std::string Check() const;
};

struct ShadingStats {
  int64_t ops = 0;
  int64_t taps = 0;      // bilinear taps read from stored blocks
  int64_t decodes = 0;   // cache misses: blocks decoded
  int64_t unstored = 0;  // operations with no stored tap
  ShadingStats& operator+=(const ShadingStats& o);
  double HitRate() const { return taps > 0 ? 1.0 - double(decodes) / double(taps) : 0.0; }
};

class Shader {
 public:
  // The file must outlive the shader. Views and lamps of the operations must exist in it.
  Shader(const ReflectanceFile& file, ShadingOptions options);
  ~Shader();
  Shader(Shader&&) noexcept;
  Shader& operator=(Shader&&) noexcept;

  // Executes the operations (reordered in place when sorted) and adds their results into the
  // columns [surfel_begin, surfel_end) of colours (3×N, linear RGB); every op's surfel must lie
  // in that range (CHECK). Clears the operations.
  ShadingStats Execute(std::vector<ShadingOp>* ops, int64_t surfel_begin, int64_t surfel_end,
                       Eigen::Matrix3Xf* colours);

  const ShadingOptions& options() const { return options_; }

 private:
  struct Scratch;
  const ReflectanceFile* file_;
  ShadingOptions options_;
  std::vector<Scratch> scratch_;                      // per thread
  std::vector<uint64_t> keys_;                        // (block · lamps + lamp) << 32 | index
  std::vector<std::vector<uint64_t>> radix_scratch_;  // per thread
  std::vector<uint32_t> order_;
  std::vector<int64_t> bucket_;
  std::vector<ShadingOp> sorted_;
};

}  // namespace srf::render
