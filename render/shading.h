#pragma once
// Deferred, sorted shading (paper section V-C, Table II). One shading operation is one look-up
// position of a surfel in one captured view (pixels, OpenCV centres) and its terms: the lamps of
// that view the look-up blends, each with an RGB weight (the ULR view weight × the lamp weight ×
// the light's colour and attenuation, eq. 11), over every light of the frame:
//
//   colour[surfel] += max(0, Σ_terms weight ⊙ bilinear(image(view, lamp), x, y))
//
// Folded (the default). The images of one view share each 8×8 block's PCA basis
// (scan/pca_block.h), so the weighted sum of the terms' reconstructions is one reconstruction with
// the weights folded into the block's coefficients, per colour channel:
//
//   a_c[k] = σ_k Σ_terms w_c u[lamp][k],   value_c(j) = m_c mean[j] + Σ_k a_c[k] e[j][k]
//
// so an operation costs one fold per block its bilinear taps touch (one, or up to four at a block
// edge) and 3K multiply-adds per tap, whatever the number of lamps and lights. The fold and the
// taps run in double, as the block decoder does (a component can be far larger than the pixel).
//
// Per lamp (fold_lamps = false, the earlier path, kept as the reference in tests and benchmarks):
// every term is its own look-up through a small cache of decoded blocks per thread (direct-mapped
// on (view, block, lamp); a miss decodes the block under that one lamp). Both paths give the same
// result to float rounding.
//
// Order. kSorted sorts a batch by view (counting sort), then inside each view by one 64-bit word
// per operation, key << 32 | index, with an LSD radix sort over the key's bits (std::sort for short
// runs): key = block (folded) or block · lamps + lamp (per lamp), so a block's data is read once
// per batch while it is in cache, as the paper found. kNaive executes in the order the operations
// were made (surfel by surfel), the paper's baseline. kAuto (the default) decides per batch from
// the operations' spread: it replays the naive order (its first kAutoWindow operations) through
// a direct-mapped table of (view, block) pairs as large as kAutoCacheBytes holds of the file's
// blocks, a model of the cache a
// core has, and sorts when more than kAutoSortMissRate of the look-ups miss it. The sort costs
// about a quarter of the folded shading pass, so it pays only when the naive order's blocks do
// not stay in cache: surfels in the build's order (spatially coherent) touch few blocks in a row,
// and even surfels in no order touch few enough when the blocks are small (measured in
// `srf bench --suite render --doll true`, both orders).
//
// Taps outside the image are clamped to its edge; taps in a block the file does not store (outside
// the silhouette) are left out and the remaining taps renormalised; an operation with no stored tap
// adds nothing and is counted (unstored).
//
// Clamp. Every weight is ≥ 0 (view and lamp weights, light colours, attenuation), so a negative
// channel of an operation's sum is the PCA reconstruction's ringing, never light: it is clamped
// to zero (clamp_negative; counted in clamped). Frames are therefore never negative.
//
// Work is split in contiguous ranges of the executed order, one per thread, each accumulating into
// its own colour buffer, summed in thread order: the result is identical run to run for a thread
// count, and sorted and naive orders agree to float rounding. Folded, an operation is summed and
// clamped whole by one thread and added in the executed order, so colours that start at zero end
// the same bits for any thread count; per lamp, an operation's terms may be split between threads.
//
//   ShadingBatch batch;
//   batch.terms.push_back({lamp, {r, g, b}});  ...
//   batch.AddOp(surfel, view, x, y);           // takes the terms added since the last op
//   Shader shader(file, {});
//   shader.Execute(&batch, first_surfel, end_surfel, &colours);   // adds into colours

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "core/enum_names.h"
#include "scan/reflectance_file.h"

namespace srf::render {

// One lamp of an operation's view and its RGB weight. 16 bytes.
struct ShadingTerm {
  uint16_t lamp = 0;
  float weight[3] = {0, 0, 0};
};

// Table II of the paper, its lamp weights moved to ShadingBatch::terms. 20 bytes.
struct ShadingOp {
  int32_t surfel = 0;
  uint16_t view = 0;
  uint16_t num_terms = 0;
  float x = 0, y = 0;       // look-up position in the view, pixels
  uint32_t first_term = 0;  // into ShadingBatch::terms
};

// The operations of a batch and their terms.
struct ShadingBatch {
  std::vector<ShadingOp> ops;
  std::vector<ShadingTerm> terms;

  // An operation of the terms added since the previous operation (none: nothing is added).
  void AddOp(int32_t surfel, uint16_t view, float x, float y);
  void clear() {
    ops.clear();
    terms.clear();
  }
  bool empty() const { return ops.empty(); }
};

enum class ShadingOrder { kAuto, kSorted, kNaive };
inline constexpr EnumName<ShadingOrder> kShadingOrderNames[] = {{ShadingOrder::kAuto, "auto"},
                                                                {ShadingOrder::kSorted, "sorted"},
                                                                {ShadingOrder::kNaive, "naive"}};
constexpr std::span<const EnumName<ShadingOrder>> NamesOf(ShadingOrder) {
  return kShadingOrderNames;
}
// kAuto's model of the cache and its threshold (render/shading.cc).
inline constexpr int64_t kAutoCacheBytes = int64_t(4) << 20;
inline constexpr double kAutoSortMissRate = 0.25;
inline constexpr int kAutoWindow = 4096;  // operations replayed

struct ShadingOptions {
  int cache_blocks = 256;  // decoded blocks per thread of the per-lamp path (a power of two)
  ShadingOrder order = ShadingOrder::kAuto;
  bool fold_lamps = true;      // false: the per-lamp path (reference)
  bool clamp_negative = true;  // false: an operation's negative channels are kept (tests)
  std::string Check() const;
};

struct ShadingStats {
  int64_t ops = 0;
  int64_t terms = 0;     // lamp look-ups the operations stand for
  int64_t taps = 0;      // bilinear taps read from stored blocks
  int64_t decodes = 0;   // folded: block folds; per lamp: cache misses (blocks decoded)
  int64_t unstored = 0;  // operations with no stored tap
  int64_t clamped = 0;   // operations with a negative channel clamped to zero
  int64_t batches = 0, sorted_batches = 0;  // batches executed, and of them sorted
  ShadingStats& operator+=(const ShadingStats& o);
};

class Shader {
 public:
  // The file must outlive the shader. Views and lamps of the operations must exist in it.
  // threads: 0, Execute splits a batch over the loops' threads (core/parallel.h); 1, it runs on
  // the calling thread alone, so that shaders of their own run at once on several threads (the
  // frame renderer's tiles). Both give the same colours (see "Work is split" above).
  Shader(const ReflectanceFile& file, ShadingOptions options, int threads = 0);
  ~Shader();
  Shader(Shader&&) noexcept;
  Shader& operator=(Shader&&) noexcept;

  // Executes the operations (reordered in place when sorted) and adds their results into the
  // columns [surfel_begin, surfel_end) of colours (3×N, linear RGB); every op's surfel must lie
  // in that range (CHECK). Clears the batch.
  ShadingStats Execute(ShadingBatch* batch, int64_t surfel_begin, int64_t surfel_end,
                       Eigen::Matrix3Xf* colours);

  const ShadingOptions& options() const { return options_; }
  // kAuto's measure: the share of the first kAutoWindow operations' look-ups, in the order
  // given, that miss a direct-mapped table of (view, block) pairs of kAutoCacheBytes.
  double NaiveMissRate(const std::vector<ShadingOp>& ops) const;

 private:
  struct Scratch;
  // One term as its own operation (the per-lamp path).
  struct LampOp {
    int32_t surfel;
    uint32_t op;  // the operation it belongs to
    uint16_t view, lamp;
    float x, y;
    float weight[3];
  };
  // body(begin, end, chunk) over [0, n): the loops' chunks, or one chunk on this thread.
  template <typename Body>
  void Chunks(int64_t n, Body&& body) const;
  template <typename Op, typename Key>
  void Sort(std::vector<Op>* ops, std::vector<Op>* sorted, Key key, bool by_lamp);
  ShadingStats ExecuteFolded(ShadingBatch* batch, int64_t begin, int64_t end,
                             Eigen::Matrix3Xf* colours);
  ShadingStats ExecutePerLamp(const ShadingBatch& batch, int64_t begin, int64_t end,
                              Eigen::Matrix3Xf* colours);

  const ReflectanceFile* file_;
  ShadingOptions options_;
  bool serial_ = false;                               // threads = 1
  bool sort_ = false;                                 // the batch being executed is sorted
  std::vector<Scratch> scratch_;                      // per thread
  std::vector<uint64_t> keys_;                        // key << 32 | index
  std::vector<std::vector<uint64_t>> radix_scratch_;  // per thread
  std::vector<uint32_t> order_;
  std::vector<int64_t> bucket_;
  std::vector<ShadingOp> sorted_;
  std::vector<LampOp> lamp_ops_, sorted_lamp_ops_;
  mutable std::vector<uint64_t> line_;  // NaiveMissRate's table
};

}  // namespace srf::render
