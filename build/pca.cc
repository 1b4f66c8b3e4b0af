#include "build/pca.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Imath/half.h>
#include <fmt/format.h>
#include <Eigen/Dense>

#include "core/check.h"
#include "core/error.h"
#include "core/parallel.h"
#include "scan/reflectance_file.h"

namespace srf::build {
namespace {

constexpr const char* kInput = "<reflectance input>";

// Per-chunk working set, sized once before the chunk's blocks (no allocation per block).
struct BlockScratch {
  Eigen::MatrixXd x;     // L x n, the block
  Eigen::MatrixXd xc;    // centred
  Eigen::MatrixXd gram;  // L x L or n x n
  Eigen::MatrixXd r;     // residual of the quantised model
  Eigen::MatrixXd u, e;  // L x Kmax, n x Kmax (unquantised, unit columns)
  Eigen::VectorXd mean, sigma, col;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig;  // sized by its first compute()
  std::vector<uint8_t> inside;                         // per block pixel: inside the image
  std::vector<uint8_t> masked;                         // per block pixel: mask pixel
  std::vector<uint16_t> mean_h, u_h, e_h;
  // Output of this chunk's contiguous range of stored blocks, in order.
  std::vector<float> sigma_out;
  std::vector<uint16_t> halves_out;
};

struct BlockResult {
  double error = 0;     // e_b
  double mask_sse = 0;  // over mask pixels
  double mask_samples = 0;
  double peak = 0;
  bool missed = false;
};

void CheckInput(const std::vector<Image>& images, const cv::Mat& mask) {
  if (images.empty()) throw InputError(kInput, "lamps", "at least one lamp image");
  if (int64_t(images.size()) > kMaxLamps)
    throw InputError(kInput, "lamps",
                     fmt::format("at most {} lamps, got {}", kMaxLamps, images.size()));
  const Image& first = images[0];
  if (first.width <= 0 || first.height <= 0 || first.width > kMaxImageSide ||
      first.height > kMaxImageSide)
    throw InputError(kInput, "lamp 0",
                     fmt::format("a size of 1..{} per side, got {}x{}", kMaxImageSide, first.width,
                                 first.height));
  for (size_t l = 0; l < images.size(); ++l) {
    const Image& im = images[l];
    if (im.channels != 3 || im.width != first.width || im.height != first.height ||
        im.data.size() != im.pixels() * 3)
      throw InputError(kInput, fmt::format("lamp {}", l),
                       fmt::format("an RGB image of {}x{}, got {}x{} with {} channels", first.width,
                                   first.height, im.width, im.height, im.channels));
  }
  if (mask.type() != CV_8UC1 || mask.cols != first.width || mask.rows != first.height)
    throw InputError(kInput, "mask",
                     fmt::format("a CV_8UC1 mask of {}x{}", first.width, first.height));
}

// Quantises, builds the residual of the first K components and returns its squared norm.
double QuantisedResidual(const BlockScratch& s, int L, int n, int K, float mean_scale,
                         Eigen::MatrixXd& r) {
  for (int j = 0; j < n; ++j) {
    const double m = double(mean_scale) * imath_half_to_float(s.mean_h[j]);
    for (int l = 0; l < L; ++l) r(l, j) = s.x(l, j) - m;
  }
  for (int k = 0; k < K; ++k) {
    const double sg = float(s.sigma[k]);
    for (int j = 0; j < n; ++j) {
      const double ej = sg * imath_half_to_float(s.e_h[size_t(j) * K + k]);
      if (ej == 0) continue;
      for (int l = 0; l < L; ++l) r(l, j) -= imath_half_to_float(s.u_h[size_t(l) * K + k]) * ej;
    }
  }
  return r.squaredNorm();
}

// Writes the half arrays for K components (u as [L][K], e as [n][K]).
void QuantiseComponents(BlockScratch& s, int L, int n, int K) {
  s.u_h.resize(size_t(L) * K);
  s.e_h.resize(size_t(n) * K);
  for (int k = 0; k < K; ++k) {
    for (int l = 0; l < L; ++l) s.u_h[size_t(l) * K + k] = imath_float_to_half(float(s.u(l, k)));
    for (int j = 0; j < n; ++j) s.e_h[size_t(j) * K + k] = imath_float_to_half(float(s.e(j, k)));
  }
}

// What every block of a view shares: its sizes and the reference of the error floor.
struct ViewShape {
  int L = 0, W = 0, H = 0;  // lamps, image size
  int B = 0, n = 0;         // block side, samples per lamp (B * B * 3)
  int kmax_rank = 0;        // the largest number of components: min(L - 1, n)
  bool lamp_gram = false;   // the L x L Gram matrix (else n x n)
  double view_rms = 0;      // over the stored blocks' samples
};

ViewShape ShapeOf(const CompressedView& view, double view_rms) {
  ViewShape v;
  v.L = view.lamps;
  v.W = view.width;
  v.H = view.height;
  v.B = view.block_size;
  v.n = view.BlockSamples();
  v.kmax_rank = std::min(v.L - 1, v.n);
  v.lamp_gram = v.L <= v.n;
  v.view_rms = view_rms;
  return v;
}

// A chunk's data, its blocks' sigmas and halves in block order, with offsets local to it.
struct ChunkData {
  std::vector<float> sigma;
  std::vector<uint16_t> halves;
};

// Sets up the view's sizes and block grid; returns the grid index of every stored block (those
// with a mask pixel), in raster order.
std::vector<int64_t> LayOutBlocks(const std::vector<Image>& images, const cv::Mat& mask, int B,
                                  CompressedView* view) {
  const int W = images[0].width, H = images[0].height;
  view->width = W;
  view->height = H;
  view->lamps = int(images.size());
  view->block_size = B;
  view->blocks_x = (W + B - 1) / B;
  view->blocks_y = (H + B - 1) / B;
  const int64_t grid = int64_t(view->blocks_x) * view->blocks_y;
  view->slot.assign(size_t(grid), -1);
  std::vector<int64_t> stored_grid;
  for (int64_t g = 0; g < grid; ++g) {
    const int bx = int(g % view->blocks_x), by = int(g / view->blocks_x);
    bool any = false;
    for (int y = by * B; y < std::min(H, by * B + B) && !any; ++y)
      for (int x = bx * B; x < std::min(W, bx * B + B) && !any; ++x) any = mask.at<uint8_t>(y, x);
    if (any) {
      view->slot[size_t(g)] = int32_t(stored_grid.size());
      stored_grid.push_back(g);
    }
  }
  return stored_grid;
}

// RMS over the stored blocks' samples, the reference of the floor; non-finite input (which would
// turn a whole block's decomposition into NaN) is rejected here.
double StoredRms(const std::vector<Image>& images, const CompressedView& view,
                 const std::vector<int64_t>& stored_grid) {
  const int L = view.lamps, W = view.width, H = view.height, B = view.block_size;
  double sumsq = 0, samples = 0;
  for (int64_t g : stored_grid) {
    const int bx = int(g % view.blocks_x), by = int(g / view.blocks_x);
    const int x1 = std::min(W, bx * B + B), y1 = std::min(H, by * B + B);
    for (int l = 0; l < L; ++l)
      for (int y = by * B; y < y1; ++y) {
        const float* row = &images[l].data[(size_t(y) * W + bx * B) * 3];
        for (int i = 0; i < (x1 - bx * B) * 3; ++i) {
          if (!std::isfinite(row[i]))
            throw InputError(kInput, fmt::format("lamp {}", l),
                             fmt::format("finite radiance, got {} at pixel ({}, {})", row[i],
                                         bx * B + i / 3, y));
          sumsq += double(row[i]) * row[i];
        }
      }
    samples += double(L) * (x1 - bx * B) * (y1 - by * B) * 3;
  }
  return samples > 0 ? std::sqrt(sumsq / samples) : 0;
}

// Sizes a chunk's working set for `blocks` blocks.
void SizeScratch(const ViewShape& v, int64_t blocks, BlockScratch* s) {
  const int rank = std::max(v.kmax_rank, 1);
  const int gsize = v.lamp_gram ? v.L : v.n;
  s->x.resize(v.L, v.n);
  s->xc.resize(v.L, v.n);
  s->r.resize(v.L, v.n);
  s->gram.resize(gsize, gsize);
  s->u.resize(v.L, rank);
  s->e.resize(v.n, rank);
  s->sigma.resize(rank);
  s->inside.resize(size_t(v.B) * v.B);
  s->masked.resize(size_t(v.B) * v.B);
  s->mean_h.resize(size_t(v.n));
  s->sigma_out.reserve(size_t(blocks) * 4);
  s->halves_out.reserve(size_t(blocks) * (size_t(v.n) + 4 * size_t(v.n + v.L)));
}

// Compresses the stored blocks of one view, one at a time, into a chunk's scratch.
class BlockCompressor {
 public:
  BlockCompressor(const std::vector<Image>& images, const cv::Mat& mask, const PcaOptions& options,
                  const ViewShape& shape, CompressedView* view)
      : images_(images), mask_(mask), options_(options), v_(shape), view_(view) {}

  // Stored block `stored`, grid block `g`: its model appended to s's outputs, its arrays of
  // `view` (offsets local to the chunk) and its result written.
  void Compress(int64_t stored, int64_t g, BlockScratch& s, BlockResult* res) const {
    const int inside_pixels = Load(g, s, res);
    const double samples = double(v_.L) * inside_pixels * 3;
    const double block_rms = std::sqrt(s.x.squaredNorm() / samples);
    const double ref = std::max(block_rms, options_.pca_floor * v_.view_rms);
    const double tol2 = options_.pca_error * options_.pca_error * ref * ref * samples;
    const float mean_scale = QuantiseMean(s);
    double err2 = 0;
    const int K = ChooseComponents(s, tol2, mean_scale, &err2);
    res->missed = err2 > tol2;
    res->error = ref > 0 ? std::sqrt(err2 / samples) / ref : 0;
    AddMaskError(s, res);
    Store(stored, s, K, mean_scale);
  }

 private:
  // The block's samples into s.x (0 outside the image) and its pixel flags; returns the number
  // of its pixels inside the image.
  int Load(int64_t g, BlockScratch& s, BlockResult* res) const {
    const int B = v_.B, W = v_.W, H = v_.H;
    const int bx = int(g % view_->blocks_x), by = int(g / view_->blocks_x);
    int inside_pixels = 0;
    for (int py = 0; py < B; ++py)
      for (int px = 0; px < B; ++px) {
        const int x = bx * B + px, y = by * B + py;
        const bool in = x < W && y < H;
        s.inside[py * B + px] = in;
        s.masked[py * B + px] = in && mask_.at<uint8_t>(y, x) != 0;
        inside_pixels += in;
      }
    for (int l = 0; l < v_.L; ++l)
      for (int py = 0; py < B; ++py)
        for (int px = 0; px < B; ++px) {
          const int p = py * B + px;
          for (int c = 0; c < 3; ++c) {
            double val = 0;
            if (s.inside[p]) {
              val = images_[l].data[(size_t(by * B + py) * W + bx * B + px) * 3 + c];
              if (s.masked[p]) res->peak = std::max(res->peak, std::abs(val));
            }
            s.x(l, 3 * p + c) = val;
          }
        }
    return inside_pixels;
  }

  // The mean over the lamps, centred samples in s.xc and the mean in half precision over its
  // largest magnitude (so it lies in [-1, 1], safely inside half's range); returns that scale.
  float QuantiseMean(BlockScratch& s) const {
    s.mean = s.x.colwise().mean().transpose();
    s.xc = s.x.rowwise() - s.mean.transpose();
    const double mean_max = s.mean.cwiseAbs().maxCoeff();
    const auto mean_scale = float(mean_max);
    for (int j = 0; j < v_.n; ++j)
      s.mean_h[j] = mean_scale > 0 ? imath_float_to_half(float(s.mean[j] / mean_scale)) : 0;
    return mean_scale;
  }

  // The principal components of s.xc into s.u, s.e, s.sigma, largest first, from the smaller
  // Gram matrix; returns how many are above numerical noise.
  int Decompose(BlockScratch& s) const {
    const int gsize = v_.lamp_gram ? v_.L : v_.n;
    if (v_.lamp_gram)
      s.gram.noalias() = s.xc * s.xc.transpose();
    else
      s.gram.noalias() = s.xc.transpose() * s.xc;
    s.eig.compute(s.gram);
    const Eigen::VectorXd& lambda = s.eig.eigenvalues();  // ascending
    const double trace = std::max(lambda.sum(), 0.0);
    // Components carrying less than 1e-14 of the energy (sigma below 1e-7 relative) are
    // numerical noise: they sit below half precision and are never needed.
    int rank = 0;
    for (int k = 0; k < v_.kmax_rank; ++k) {
      const double lam = lambda[gsize - 1 - k];
      if (!(lam > 1e-14 * trace)) break;
      if (v_.lamp_gram) {
        s.col.noalias() = s.xc.transpose() * s.eig.eigenvectors().col(gsize - 1 - k);
        const double sg = s.col.norm();
        if (!(sg > 0)) break;
        s.e.col(k) = s.col / sg;
        s.u.col(k) = s.eig.eigenvectors().col(gsize - 1 - k);
        s.sigma[k] = sg;
      } else {
        s.col.noalias() = s.xc * s.eig.eigenvectors().col(gsize - 1 - k);
        const double sg = s.col.norm();
        if (!(sg > 0)) break;
        s.u.col(k) = s.col / sg;
        s.e.col(k) = s.eig.eigenvectors().col(gsize - 1 - k);
        s.sigma[k] = sg;
      }
      // Sign: the largest-magnitude entry of e_k positive, the first one on a tie.
      Eigen::Index arg = 0;
      s.e.col(k).cwiseAbs().maxCoeff(&arg);
      if (s.e(arg, k) < 0) {
        s.e.col(k) = -s.e.col(k);
        s.u.col(k) = -s.u.col(k);
      }
      ++rank;
    }
    return rank;
  }

  // The number of components K stored: none when the quantised mean meets the target, else the
  // fewest whose discarded energy meets it, grown while the quantised model misses it. Leaves
  // the quantised K components in s.u_h, s.e_h, the model's residual in s.r and its squared
  // norm in *err2.
  int ChooseComponents(BlockScratch& s, double tol2, float mean_scale, double* err2) const {
    const int L = v_.L, n = v_.n;
    *err2 = QuantisedResidual(s, L, n, 0, mean_scale, s.r);
    if (!(*err2 > tol2 && v_.kmax_rank > 0)) return 0;
    const int rank = Decompose(s);
    const int gsize = v_.lamp_gram ? L : n;
    const Eigen::VectorXd& lambda = s.eig.eigenvalues();
    double discarded = s.xc.squaredNorm();
    int K = 0;
    while (K < rank && discarded > tol2) discarded -= lambda[gsize - 1 - K++];
    for (K = std::max(K, 1); K <= rank; ++K) {
      QuantiseComponents(s, L, n, K);
      *err2 = QuantisedResidual(s, L, n, K, mean_scale, s.r);
      if (*err2 <= tol2) break;
    }
    if (K > rank) K = rank;  // missed at the largest K; s.r and err2 hold that model
    if (rank == 0) {
      K = 0;
      *err2 = QuantisedResidual(s, L, n, 0, mean_scale, s.r);
    }
    return K;
  }

  // The residual's squared error over the block's mask pixels.
  void AddMaskError(const BlockScratch& s, BlockResult* res) const {
    for (int p = 0; p < v_.B * v_.B; ++p) {
      if (!s.masked[p]) continue;
      for (int c = 0; c < 3; ++c) res->mask_sse += s.r.col(3 * p + c).squaredNorm();
      res->mask_samples += 3.0 * v_.L;
    }
  }

  // The block's arrays, and its sigmas and halves appended to the chunk's outputs.
  void Store(int64_t stored, BlockScratch& s, int K, float mean_scale) const {
    const auto i = size_t(stored);
    view_->num_components[i] = uint16_t(K);
    view_->mean_scale[i] = mean_scale;
    view_->sigma_offset[i] = uint32_t(s.sigma_out.size());
    view_->half_offset[i] = s.halves_out.size();
    for (int k = 0; k < K; ++k) s.sigma_out.push_back(float(s.sigma[k]));
    s.halves_out.insert(s.halves_out.end(), s.mean_h.begin(), s.mean_h.end());
    if (K > 0) {
      s.halves_out.insert(s.halves_out.end(), s.u_h.begin(), s.u_h.begin() + size_t(v_.L) * K);
      s.halves_out.insert(s.halves_out.end(), s.e_h.begin(), s.e_h.begin() + size_t(v_.n) * K);
    }
  }

  const std::vector<Image>& images_;
  const cv::Mat& mask_;
  const PcaOptions& options_;
  const ViewShape& v_;
  CompressedView* view_;  // each block writes its own entries only
};

// The chunks' data concatenated in chunk order, each block's local offsets shifted by those of
// the chunks before its own (chunk c holds the blocks of ChunkRange(S, c)).
void JoinChunks(std::vector<ChunkData>& chunks, CompressedView* view) {
  const int64_t S = view->StoredBlocks();
  size_t sigma_total = 0, half_total = 0;
  for (const ChunkData& c : chunks) {
    sigma_total += c.sigma.size();
    half_total += c.halves.size();
  }
  CHECK_MSG(sigma_total <= std::numeric_limits<uint32_t>::max(), "{} sigmas", sigma_total);
  view->sigma.reserve(sigma_total);
  view->halves.reserve(half_total);
  for (int c = 0; c < int(chunks.size()); ++c) {
    const IndexRange blocks = ChunkRange(S, c);
    const auto sigma_base = uint32_t(view->sigma.size());
    const uint64_t half_base = view->halves.size();
    for (int64_t i = blocks.begin; i < blocks.end; ++i) {
      view->sigma_offset[size_t(i)] += sigma_base;
      view->half_offset[size_t(i)] += half_base;
    }
    view->sigma.insert(view->sigma.end(), chunks[size_t(c)].sigma.begin(),
                       chunks[size_t(c)].sigma.end());
    view->halves.insert(view->halves.end(), chunks[size_t(c)].halves.begin(),
                        chunks[size_t(c)].halves.end());
  }
}

PcaViewStats ViewStats(const CompressedView& view, const std::vector<BlockResult>& results) {
  const int64_t S = view.StoredBlocks();
  const double L = view.lamps, n = view.BlockSamples();
  PcaViewStats v;
  v.blocks = int64_t(view.slot.size());
  v.stored_blocks = S;
  v.raw_bytes = L * view.width * view.height * 3 * 4;
  v.stored_raw_bytes = L * n * 4 * double(S);
  v.compressed_bytes = double(ViewChunkBytes(view));
  double error_sum = 0;
  for (int64_t i = 0; i < S; ++i) {
    const BlockResult& r = results[size_t(i)];
    const int K = view.num_components[size_t(i)];
    v.mean_only_blocks += K == 0;
    v.target_missed_blocks += r.missed;
    v.components += K;
    v.max_components = std::max(v.max_components, K);
    v.worst_block_error = std::max(v.worst_block_error, r.error);
    error_sum += r.error;
    v.mask_sse += r.mask_sse;
    v.mask_samples += r.mask_samples;
    v.peak = std::max(v.peak, r.peak);
  }
  v.mean_block_error = S > 0 ? error_sum / double(S) : 0;
  return v;
}

}  // namespace

std::string PcaOptions::Check() const {
  if (pca_block < 1 || pca_block > 64)
    return fmt::format("pca_block: expected 1..64 pixels, got {}", pca_block);
  if (!(pca_error >= 0 && pca_error < 1))
    return fmt::format("pca_error: expected a relative error in [0, 1), got {}", pca_error);
  if (!(pca_floor >= 0 && pca_floor <= 1))
    return fmt::format("pca_floor: expected a fraction in [0, 1], got {}", pca_floor);
  return {};
}

double PcaViewStats::Psnr() const {
  if (mask_samples <= 0) return 0;
  const double mse = mask_sse / mask_samples;
  if (mse <= 0) return std::numeric_limits<double>::infinity();
  return 10 * std::log10(peak * peak / mse);
}

void PcaReport::Add(const PcaViewStats& v) {
  views.push_back(v);
  PcaViewStats& t = total;
  const double blocks_before = double(t.stored_blocks);
  t.blocks += v.blocks;
  t.stored_blocks += v.stored_blocks;
  t.mean_only_blocks += v.mean_only_blocks;
  t.target_missed_blocks += v.target_missed_blocks;
  t.components += v.components;
  t.max_components = std::max(t.max_components, v.max_components);
  t.raw_bytes += v.raw_bytes;
  t.stored_raw_bytes += v.stored_raw_bytes;
  t.compressed_bytes += v.compressed_bytes;
  t.worst_block_error = std::max(t.worst_block_error, v.worst_block_error);
  if (t.stored_blocks > 0)
    t.mean_block_error =
        (t.mean_block_error * blocks_before + v.mean_block_error * double(v.stored_blocks)) /
        double(t.stored_blocks);
  t.mask_sse += v.mask_sse;
  t.mask_samples += v.mask_samples;
  t.peak = std::max(t.peak, v.peak);
}

std::string PcaReport::Summary() const {
  auto line = [&](const std::string& name, const PcaViewStats& v) {
    return fmt::format(
        "{}: ratio {:.1f}x (stored blocks {:.1f}x), PSNR {:.2f} dB (peak {:.4g}), block error "
        "mean {:.2e} worst {:.2e} (target {:.2e}{}), blocks {}/{} stored, {} mean only, "
        "components mean {:.2f} max {}\n",
        name, v.Ratio(), v.StoredRatio(), v.Psnr(), v.peak, v.mean_block_error, v.worst_block_error,
        options.pca_error,
        v.target_missed_blocks ? fmt::format(", MISSED in {} blocks", v.target_missed_blocks)
                               : std::string(", met"),
        v.stored_blocks, v.blocks, v.mean_only_blocks,
        v.stored_blocks ? double(v.components) / double(v.stored_blocks) : 0.0, v.max_components);
  };
  std::string s;
  for (size_t i = 0; i < views.size(); ++i) s += line(fmt::format("view {}", i), views[i]);
  s += line("total", total);
  return s;
}

CompressedView CompressView(const std::vector<Image>& images, const cv::Mat& mask,
                            const PcaOptions& options, PcaViewStats* stats) {
  const std::string problem = options.Check();
  if (!problem.empty()) throw InputError("<options>", "", problem);
  CheckInput(images, mask);

  CompressedView view;
  const std::vector<int64_t> stored_grid = LayOutBlocks(images, mask, options.pca_block, &view);
  const ViewShape shape = ShapeOf(view, StoredRms(images, view, stored_grid));

  const auto S = int64_t(stored_grid.size());
  view.num_components.assign(size_t(S), 0);
  view.mean_scale.assign(size_t(S), 0.f);
  view.sigma_offset.assign(size_t(S), 0);
  view.half_offset.assign(size_t(S), 0);
  std::vector<BlockResult> results(static_cast<size_t>(S));
  std::vector<ChunkData> chunks(static_cast<size_t>(NumChunks(S)));
  const BlockCompressor compressor(images, mask, options, shape, &view);
  ParallelForChunks(S, [&](int64_t begin, int64_t end, int chunk) {
    BlockScratch s;
    SizeScratch(shape, end - begin, &s);
    for (int64_t i = begin; i < end; ++i)
      compressor.Compress(i, stored_grid[size_t(i)], s, &results[size_t(i)]);
    chunks[size_t(chunk)] = {std::move(s.sigma_out), std::move(s.halves_out)};
  });
  JoinChunks(chunks, &view);
  if (stats) *stats = ViewStats(view, results);
  return view;
}

Image DecodeLampImage(const CompressedView& view, int lamp) {
  CHECK(lamp >= 0 && lamp < view.lamps);
  Image out(view.width, view.height, 3);
  const int B = view.block_size, n = view.BlockSamples();
  std::vector<double> a(size_t(std::max(view.lamps, 1)));
  std::vector<float> block(static_cast<size_t>(n));
  const LampWeight w{lamp, 1.f};
  for (int by = 0; by < view.blocks_y; ++by)
    for (int bx = 0; bx < view.blocks_x; ++bx) {
      const int32_t slot = view.slot[size_t(by) * view.blocks_x + bx];
      if (slot < 0) continue;
      const PcaBlock b = view.Block(slot);
      const double mf = FoldWeights(b, std::span(&w, 1), a.data());
      EvalBlock(b, mf, a.data(), block.data());
      for (int py = 0; py < B; ++py)
        for (int px = 0; px < B; ++px) {
          const int x = bx * B + px, y = by * B + py;
          if (x >= view.width || y >= view.height) continue;
          for (int c = 0; c < 3; ++c) out.at(x, y, c) = block[size_t(3 * (py * B + px) + c)];
        }
    }
  return out;
}

PcaReport CompressReflectance(const fs::path& path, int num_views,
                              const std::function<ReflectanceViewInput(int)>& load,
                              const PcaOptions& options) {
  const std::string problem = options.Check();
  if (!problem.empty()) throw InputError("<options>", "", problem);
  if (num_views < 1 || uint64_t(num_views) > kMaxReflectanceViews)
    throw InputError("<reflectance input>", "views",
                     fmt::format("1..{} views, got {}", kMaxReflectanceViews, num_views));
  PcaReport report;
  report.options = options;
  std::unique_ptr<ReflectanceWriter> writer;
  for (int i = 0; i < num_views; ++i) {
    const ReflectanceViewInput in = load(i);
    if (writer && int(in.lamps.size()) != writer->num_lamps())
      throw InputError(
          "<reflectance input>", fmt::format("view {}", i),
          fmt::format("{} lamp images like view 0, got {}", writer->num_lamps(), in.lamps.size()));
    PcaViewStats stats;
    const CompressedView v = CompressView(in.lamps, in.mask, options, &stats);
    if (!writer)
      writer = std::make_unique<ReflectanceWriter>(path, num_views, v.lamps, v.block_size);
    writer->Add(v);
    report.Add(stats);
  }
  writer->Commit();
  return report;
}

}  // namespace srf::build
