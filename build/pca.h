#pragma once
// PCA compression of a view's reflectance images, after Matusik et al.
//
// Input: one view's HDR images under all L lamps (RGB float) and the view's object mask. The
// image is cut into B x B blocks (edge blocks padded with zeros, which cost nothing: a zero
// column stays zero after centring). A block with no mask pixel is not stored. A stored block is
// the L x n matrix X (n = B*B*3, row l = the block's pixels and channels under lamp l), written as
//
//   X = 1 m^T + sum_{k<K} sigma_k u_k e_k^T      (m: mean over lamps; u_k, e_k unit vectors)
//
// from the eigen-decomposition of the Gram matrix of the centred X_c = X - 1 m^T (the L x L
// X_c X_c^T, or the n x n X_c^T X_c when n < L), in double. The centred matrix has rank at most
// L - 1, so K <= min(L - 1, n). Each component's sign is fixed so that its largest-magnitude
// entry of e_k is positive (the first such entry on a tie): the same data always gives the same
// bits, for any thread count.
//
// Error measure. HDR blocks differ by orders of magnitude, and an absolute target would spend
// every component on highlights and truncate dark blocks to their mean. The target is relative
// to the block itself, with a floor tied to the view so that noise in near-black blocks does not
// buy components:
//
//   e_b = RMS(X - X^) / max(RMS(X), floor * RMS_view)      required: e_b <= pca_error
//
// where RMS runs over the block's L * (pixels inside the image) * 3 samples (background pixels
// of a boundary block included: the block is decoded whole) and RMS_view over all samples of the
// view's stored blocks. This is the relative Frobenius error, i.e. an absolute
// RMS error after scaling each block to unit RMS. K is the fewest components whose discarded
// eigenvalues meet the target; the data is then quantised (below) and the error recomputed
// from the quantised values; while it still misses, K grows. A block that misses the target
// at the largest K is counted in the report (target_missed_blocks).
//
// Storage per stored block: the mean as half floats divided by a per-block scale (float, the
// largest |m|), sigma_k as float, u_k (L entries) and e_k (n entries) as half floats; a block whose
// target is met by the mean alone (constant over lamps, black, or below the floor) stores the
// mean alone. Half floats keep 11 significant bits (relative error <= 2^-11), well below any
// useful target; their effect is inside the measured e_b.
//
// Report: per view the compression ratio against the uncompressed float32 RGB images of the view
// (L * W * H * 3 * 4 bytes, the baseline of the paper's "factor of 10"), also against the
// stored blocks alone, and PSNR over the mask pixels (all lamps, channels),
//   PSNR = 10 log10(peak^2 / MSE),  peak = the largest input value over the view's mask pixels,
// overall: the MSE over all views' mask samples against the largest peak.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "core/fs.h"
#include "core/image.h"
#include "scan/pca_block.h"

namespace srf::build {

struct PcaOptions {
  int pca_block = 8;        // block side in pixels
  double pca_error = 0.01;  // target e_b (relative RMS error per block)
  double pca_floor = 0.01;  // floor of the error reference, as a fraction of the view's RMS
  template <typename V>
  void Visit(V&& v) {
    v("pca_block", pca_block, "PCA block side in pixels");
    v("pca_error", pca_error, "PCA error target: RMS error relative to the block's RMS");
    v("pca_floor", pca_floor, "floor of the error reference, fraction of the view's RMS");
  }
  std::string Check() const;  // "" when valid
};

struct PcaViewStats {
  int64_t blocks = 0;                // grid blocks
  int64_t stored_blocks = 0;         // with at least one mask pixel
  int64_t mean_only_blocks = 0;      // stored as the mean alone
  int64_t target_missed_blocks = 0;  // e_b > pca_error at the largest K
  int64_t components = 0;            // sum of K over stored blocks
  int max_components = 0;
  double raw_bytes = 0;          // L * W * H * 3 * 4
  double stored_raw_bytes = 0;   // L * n * 4 per stored block
  double compressed_bytes = 0;   // the view's chunk in the reflectance file
  double worst_block_error = 0;  // max e_b
  double mean_block_error = 0;   // mean e_b over stored blocks
  double mask_sse = 0;           // over mask pixels, all lamps and channels
  double mask_samples = 0;
  double peak = 0;  // largest input value over mask pixels

  double Ratio() const { return compressed_bytes > 0 ? raw_bytes / compressed_bytes : 0; }
  double StoredRatio() const {
    return compressed_bytes > 0 ? stored_raw_bytes / compressed_bytes : 0;
  }
  double Psnr() const;  // dB; +inf for an exact reconstruction
};

struct PcaReport {
  PcaOptions options;
  std::vector<PcaViewStats> views;
  PcaViewStats total;  // sums; worst error the max; peak the max; mean error over all blocks
  bool TargetMet() const { return total.target_missed_blocks == 0; }
  // One line per view and a total line.
  std::string Summary() const;
  // Adds a view's statistics to `views` and folds them into `total`.
  void Add(const PcaViewStats& view);
};

// Compresses one view. lamp_images: L >= 1 RGB images of one size; mask: CV_8UC1 of that size,
// non-zero = object. Throws InputError (file "<reflectance input>") on inconsistent input and
// on options that fail Check(). Deterministic for a given input, whatever the thread count.
CompressedView CompressView(const std::vector<Image>& lamp_images, const cv::Mat& mask,
                            const PcaOptions& options, PcaViewStats* stats = nullptr);

// Decodes one lamp image of a compressed view (blocks not stored are 0). For tests and tools;
// the renderer uses the file's decoder (scan/reflectance_file.h).
Image DecodeLampImage(const CompressedView& view, int lamp);

// One view's input to the compressor: its HDR images under every lamp and its object mask.
struct ReflectanceViewInput {
  std::vector<Image> lamps;
  cv::Mat mask;
};

// The stage's compression step: compresses views 0 .. num_views-1 (load(i) gives view i; one
// view is in memory at a time) into the reflectance file at `path`, written atomically, and
// returns the report (per view and overall). Every view must have the first view's lamp count
// (InputError otherwise, as for any inconsistent input of CompressView).
PcaReport CompressReflectance(const fs::path& path, int num_views,
                              const std::function<ReflectanceViewInput(int)>& load,
                              const PcaOptions& options);

}  // namespace srf::build
