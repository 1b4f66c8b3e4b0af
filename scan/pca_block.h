#pragma once
// One stored PCA block, as pointers into its arrays (a CompressedView in memory or a mapped
// reflectance file), and its reconstruction (the build stage's build/pca.h gives the model):
//
//   X[l][j] = mean_scale * mean[j] + sum_k sigma_k u[l][k] e[j][k]      (j = 3 * pixel + channel)
//
// Because the sum over lamps is linear, lamp weights fold into the coefficients first:
//
//   sum_l w_l X[l][j] = (sum_l w_l) mean_scale mean[j] + sum_k a_k e[j][k],
//   a_k = sigma_k sum_l w_l u[l][k]
//
// so a pixel under any lamp combination is one pass over the block's K components; e is stored
// sample-major so that pass reads 3K contiguous halves. The sums run in double: a component term
// can be far larger than the pixel (a dark pixel next to a highlight is a cancellation), and
// float accumulation would lose the pixel's relative precision there. Halves are IEEE 754 binary16,
// decoded by Imath (imath_half_to_float: a lookup in its 65536-entry table, or F16C where the
// compiler targets it; both exact).

#include <cstdint>
#include <span>
#include <vector>

#include <Imath/half.h>

#include "core/check.h"

namespace srf {

struct LampWeight {
  int32_t lamp = 0;
  float weight = 0;
};

struct PcaBlock {
  int num_components = 0;  // K
  int samples = 0;         // n = B * B * 3
  float mean_scale = 0;
  const float* sigma = nullptr;    // [K]
  const uint16_t* mean = nullptr;  // [n] half
  const uint16_t* u = nullptr;     // [L][K] half
  const uint16_t* e = nullptr;     // [n][K] half
};

// Folds lamp weights into a[K] (caller's storage, at least K entries); returns the mean's factor
// (sum_l w_l) * mean_scale. Lamp indices must be valid (the caller checks them once).
inline double FoldWeights(const PcaBlock& b, std::span<const LampWeight> weights, double* a) {
  const int K = b.num_components;
  double wsum = 0;
  for (int k = 0; k < K; ++k) a[k] = 0;
  for (const LampWeight& w : weights) {
    wsum += w.weight;
    const uint16_t* u = b.u + size_t(w.lamp) * K;
    for (int k = 0; k < K; ++k) a[k] += double(w.weight) * imath_half_to_float(u[k]);
  }
  for (int k = 0; k < K; ++k) a[k] *= b.sigma[k];
  return wsum * double(b.mean_scale);
}

// RGB of local pixel p (0 .. B*B-1) from folded weights.
inline void EvalPixel(const PcaBlock& b, double mean_factor, const double* a, int p, float* rgb) {
  const int K = b.num_components;
  const int j0 = 3 * p;
  for (int c = 0; c < 3; ++c) {
    const uint16_t* e = b.e + size_t(j0 + c) * K;
    double v = mean_factor * imath_half_to_float(b.mean[j0 + c]);
    for (int k = 0; k < K; ++k) v += a[k] * imath_half_to_float(e[k]);
    rgb[c] = float(v);
  }
}

// All n samples of the block from folded weights.
inline void EvalBlock(const PcaBlock& b, double mean_factor, const double* a, float* out) {
  const int K = b.num_components;
  for (int j = 0; j < b.samples; ++j) {
    const uint16_t* e = b.e + size_t(j) * K;
    double v = mean_factor * imath_half_to_float(b.mean[j]);
    for (int k = 0; k < K; ++k) v += a[k] * imath_half_to_float(e[k]);
    out[j] = float(v);
  }
}

// Largest lamp count and image side the compressor and the file accept.
inline constexpr int kMaxLamps = 4096;
inline constexpr int kMaxImageSide = 65536;

// One view, compressed; arrays of attributes per stored block (raster order of blocks).
struct CompressedView {
  int width = 0, height = 0, lamps = 0, block_size = 0;
  int blocks_x = 0, blocks_y = 0;
  // Per grid block (blocks_y * blocks_x, row-major): the stored-block index, or -1.
  std::vector<int32_t> slot;
  // Per stored block.
  std::vector<uint16_t> num_components;  // K
  std::vector<float> mean_scale;         // m = mean_scale * half(mean)
  std::vector<uint32_t> sigma_offset;    // first sigma of the block in `sigma`
  std::vector<uint64_t> half_offset;     // first half of the block in `halves`
  // Data: sigma[K] per block; halves per block: mean[n], u[L][K] (lamp-major), e[K][n].
  std::vector<float> sigma;
  std::vector<uint16_t> halves;

  int BlockSamples() const { return block_size * block_size * 3; }  // n
  int64_t StoredBlocks() const { return int64_t(num_components.size()); }
  PcaBlock Block(int64_t stored) const {
    CHECK(stored >= 0 && stored < StoredBlocks());
    PcaBlock b;
    b.num_components = num_components[stored];
    b.samples = BlockSamples();
    b.mean_scale = mean_scale[stored];
    b.sigma = sigma.data() + sigma_offset[stored];
    b.mean = halves.data() + half_offset[stored];
    b.u = b.mean + b.samples;
    b.e = b.u + size_t(lamps) * b.num_components;
    return b;
  }
};

}  // namespace srf
