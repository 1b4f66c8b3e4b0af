#include "render/shading.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>

#include <fmt/format.h>

#include "core/check.h"
#include "core/parallel.h"

namespace srf::render {

std::string ShadingOptions::Check() const {
  if (cache_blocks < 1 || cache_blocks > (1 << 20) || !std::has_single_bit(unsigned(cache_blocks)))
    return fmt::format("cache_blocks must be a power of two in 1..2^20, got {}", cache_blocks);
  return {};
}

ShadingStats& ShadingStats::operator+=(const ShadingStats& o) {
  batches += o.batches;
  sorted_batches += o.sorted_batches;
  ops += o.ops;
  terms += o.terms;
  taps += o.taps;
  decodes += o.decodes;
  unstored += o.unstored;
  clamped += o.clamped;
  return *this;
}

void ShadingBatch::AddOp(int32_t surfel, uint16_t view, float x, float y) {
  const uint32_t first = ops.empty() ? 0 : ops.back().first_term + ops.back().num_terms;
  CHECK(terms.size() >= first);
  const size_t count = terms.size() - first;
  if (count == 0) return;
  CHECK_MSG(count <= 0xffff, "{} terms in one shading operation", count);
  CHECK(terms.size() <= 0xffffffffu);
  ops.push_back({surfel, view, uint16_t(count), x, y, first});
}

struct Shader::Scratch {
  std::vector<uint64_t> tag;   // per-lamp cache, per line: view << 40 | slot << 16 | lamp, ~0 empty
  std::vector<float> data;     // per-lamp cache, per line: B*B*3 decoded samples
  std::vector<float> accum;    // 3 per surfel of the executed range (folded) or 4 per op (per lamp)
  std::vector<double> folded;  // 3 K coefficients of the block being folded
  ShadingStats stats;
};

Shader::Shader(const ReflectanceFile& file, ShadingOptions options, int threads)
    : file_(&file), options_(options), serial_(threads == 1) {
  CHECK_MSG(options_.Check().empty(), "{}", options_.Check());
  CHECK_MSG(threads == 0 || threads == 1, "Shader threads must be 0 or 1, got {}", threads);
  const int samples = file.block_size() * file.block_size() * 3;
  scratch_.resize(serial_ ? 1 : ThreadCount());
  for (Scratch& s : scratch_) {
    if (!options_.fold_lamps) {
      s.tag.assign(options_.cache_blocks, ~uint64_t(0));
      s.data.resize(size_t(options_.cache_blocks) * samples);
    }
    s.folded.resize(3 * size_t(kMaxLamps));
  }
}
Shader::~Shader() = default;
Shader::Shader(Shader&&) noexcept = default;
Shader& Shader::operator=(Shader&&) noexcept = default;

namespace {

// The cache line of (view, slot, lamp): a multiplicative hash, so neighbouring blocks of one view
// and lamp spread over the lines.
inline uint32_t Line(uint64_t tag, uint32_t mask) {
  return uint32_t((tag * 0x9E3779B97F4A7C15ull) >> 40) & mask;
}

// Sorts words whose high 32 bits are below max_key (≤ 2^32): std::sort for short runs, else a
// least-significant-digit radix sort over the high bits in 8-bit digits (stable, so words with
// equal keys keep their ascending low bits: the same order as sorting the whole words).
void SortKeys(uint64_t* keys, int64_t n, uint64_t max_key, std::vector<uint64_t>* scratch) {
  if (n < 256) {
    std::sort(keys, keys + n);
    return;
  }
  const int bits = std::bit_width(max_key > 0 ? max_key - 1 : 0);
  scratch->resize(n);
  uint64_t* from = keys;
  uint64_t* to = scratch->data();
  for (int shift = 32; shift < 32 + bits; shift += 8) {
    std::array<int64_t, 257> count{};
    for (int64_t i = 0; i < n; ++i) ++count[((from[i] >> shift) & 0xff) + 1];
    for (int d = 0; d < 256; ++d) count[d + 1] += count[d];
    for (int64_t i = 0; i < n; ++i) to[count[(from[i] >> shift) & 0xff]++] = from[i];
    std::swap(from, to);
  }
  if (from != keys) std::copy(from, from + n, keys);
}

// The grid block of a look-up position (its top-left tap, clamped into the image).
inline uint64_t BlockOf(const ReflectanceView& rv, float fx, float fy) {
  const int B = rv.block_size();
  const int x = int(std::clamp(std::floor(fx), 0.f, float(rv.width() - 1)));
  const int y = int(std::clamp(std::floor(fy), 0.f, float(rv.height() - 1)));
  return uint64_t(y / B) * uint64_t(rv.blocks_x()) + uint64_t(x / B);
}

// The four bilinear taps of a look-up position, clamped to the image's edge, and their weights.
struct Taps {
  int x[4], y[4];
  float w[4];
};

inline Taps BilinearTaps(const ReflectanceView& rv, float fx, float fy) {
  // Clamped before the conversion to int: a position far outside the image reads its edge.
  const float fx0 = std::clamp(std::floor(fx), -1.f, float(rv.width()));
  const float fy0 = std::clamp(std::floor(fy), -1.f, float(rv.height()));
  const float ax = std::clamp(fx - fx0, 0.f, 1.f), ay = std::clamp(fy - fy0, 0.f, 1.f);
  const int x0 = int(fx0), y0 = int(fy0);
  const int xa = std::clamp(x0, 0, rv.width() - 1), xb = std::clamp(x0 + 1, 0, rv.width() - 1);
  const int ya = std::clamp(y0, 0, rv.height() - 1), yb = std::clamp(y0 + 1, 0, rv.height() - 1);
  Taps t;
  for (int tap = 0; tap < 4; ++tap) {
    const int dx = tap & 1, dy = tap >> 1;
    t.x[tap] = dx ? xb : xa;
    t.y[tap] = dy ? yb : ya;
    t.w[tap] = (dx ? ax : 1 - ax) * (dy ? ay : 1 - ay);
  }
  return t;
}

// Folds an operation's terms into the block's coefficients, per channel: a[c K + k] and the
// mean's factors mf[c] (scan/pca_block.h, FoldWeights, with RGB weights).
inline void FoldTerms(const PcaBlock& b, const ShadingTerm* terms, int count, double* a,
                      double* mf) {
  const int K = b.num_components;
  std::fill(a, a + 3 * K, 0.0);
  double wsum[3] = {0, 0, 0};
  for (int t = 0; t < count; ++t) {
    const ShadingTerm& term = terms[t];
    const double w0 = term.weight[0], w1 = term.weight[1], w2 = term.weight[2];
    wsum[0] += w0;
    wsum[1] += w1;
    wsum[2] += w2;
    const uint16_t* u = b.u + size_t(term.lamp) * K;
    for (int k = 0; k < K; ++k) {
      const double uk = imath_half_to_float(u[k]);
      a[k] += w0 * uk;
      a[K + k] += w1 * uk;
      a[2 * K + k] += w2 * uk;
    }
  }
  for (int c = 0; c < 3; ++c) {
    for (int k = 0; k < K; ++k) a[c * K + k] *= b.sigma[k];
    mf[c] = wsum[c] * double(b.mean_scale);
  }
}

// RGB of local pixel p from folded per-channel coefficients.
inline void EvalFolded(const PcaBlock& b, const double* a, const double* mf, int p, double* rgb) {
  const int K = b.num_components;
  for (int c = 0; c < 3; ++c) {
    const int j = 3 * p + c;
    const uint16_t* e = b.e + size_t(j) * K;
    const double* ac = a + c * K;
    double v = mf[c] * imath_half_to_float(b.mean[j]);
    for (int k = 0; k < K; ++k) v += ac[k] * imath_half_to_float(e[k]);
    rgb[c] = v;
  }
}

}  // namespace

template <typename Body>
void Shader::Chunks(int64_t n, Body&& body) const {
  if (!serial_) {
    ParallelForChunks(n, body);
  } else if (n > 0) {
    body(int64_t(0), n, 0);
  }
}

// Counting sort by view (stable), then each view's operations by key(op, view) << 32 | index:
// a total order, the result independent of the sort's stability.
template <typename Op, typename Key>
void Shader::Sort(std::vector<Op>* ops_in, std::vector<Op>* sorted, Key key, bool by_lamp) {
  std::vector<Op>& ops = *ops_in;
  const auto n = int64_t(ops.size());
  const int views = file_->num_views();
  CHECK(n < (int64_t(1) << 32));  // an operation's index fits the low half of a sort key
  bucket_.assign(views + 1, 0);
  radix_scratch_.resize(serial_ ? 1 : ThreadCount());  // indexed by the loop's chunk
  for (const Op& op : ops) {
    CHECK(op.view < views);
    ++bucket_[op.view + 1];
  }
  for (int v = 0; v < views; ++v) bucket_[v + 1] += bucket_[v];
  order_.resize(n);
  {
    std::vector<int64_t> next(bucket_.begin(), bucket_.end() - 1);
    for (int64_t i = 0; i < n; ++i) order_[next[ops[i].view]++] = uint32_t(i);
  }
  keys_.resize(n);
  auto sort_view = [&](int64_t v, int t) {
    const int64_t a = bucket_[v], b = bucket_[v + 1];
    if (a == b) return;
    const ReflectanceView& rv = file_->View(int(v));
    const uint64_t max_key = uint64_t(rv.blocks_x()) * uint64_t(rv.blocks_y()) *
                             (by_lamp ? uint64_t(rv.lamps()) : uint64_t(1));
    CHECK_MSG(max_key <= (uint64_t(1) << 32), "view {}: {} sort keys", v, max_key);
    for (int64_t j = a; j < b; ++j) keys_[j] = key(ops[order_[j]], rv) << 32 | order_[j];
    SortKeys(keys_.data() + a, b - a, max_key, &radix_scratch_[t]);
  };
  sorted->resize(n);
  auto gather = [&](int64_t j) { (*sorted)[j] = ops[uint32_t(keys_[j])]; };
  if (serial_) {
    for (int v = 0; v < views; ++v) sort_view(v, 0);
    for (int64_t j = 0; j < n; ++j) gather(j);
  } else {
    ParallelFor(views, sort_view);
    ParallelFor(n, gather);
  }
  ops.swap(*sorted);
}

double Shader::NaiveMissRate(const std::vector<ShadingOp>& ops) const {
  if (ops.empty()) return 0;
  // The table's lines: the cache's bytes over the mean bytes of a stored block of the first
  // operation's view (its PCA data, scan/pca_block.h), a power of two in [16, 2^16].
  const ReflectanceView& first = file_->View(ops.front().view);
  const int64_t stored = std::max<int64_t>(1, first.stored_blocks());
  const double block_bytes = std::max(1.0, double(first.data_bytes()) / double(stored));
  const auto want = uint64_t(std::clamp(double(kAutoCacheBytes) / block_bytes, 16.0, 65536.0));
  const uint64_t lines = std::bit_floor(want);
  line_.assign(lines, ~uint64_t(0));
  // The first kAutoWindow operations: the naive order's locality shows in any stretch of it,
  // and the whole batch would cost a tenth of the shading pass.
  const size_t n = std::min(ops.size(), size_t(kAutoWindow));
  int64_t misses = 0;
  int view_index = -1;
  const ReflectanceView* view = nullptr;
  for (size_t i = 0; i < n; ++i) {
    const ShadingOp& op = ops[i];
    if (op.view != view_index) {
      view = &file_->View(op.view);
      view_index = op.view;
    }
    const uint64_t key = uint64_t(op.view) << 32 | BlockOf(*view, op.x, op.y);
    uint64_t& slot = line_[Line(key, uint32_t(lines - 1))];
    misses += slot != key;
    slot = key;
  }
  return double(misses) / double(n);
}

ShadingStats Shader::Execute(ShadingBatch* batch, int64_t begin, int64_t end,
                             Eigen::Matrix3Xf* colours) {
  CHECK(begin >= 0 && begin <= end && end <= colours->cols());
  for (Scratch& s : scratch_) s.stats = {};
  sort_ = options_.order == ShadingOrder::kSorted ||
          (options_.order == ShadingOrder::kAuto && NaiveMissRate(batch->ops) > kAutoSortMissRate);
  ShadingStats total = options_.fold_lamps ? ExecuteFolded(batch, begin, end, colours)
                                           : ExecutePerLamp(*batch, begin, end, colours);
  total.batches = 1;
  total.sorted_batches = sort_ ? 1 : 0;
  batch->clear();
  return total;
}

ShadingStats Shader::ExecuteFolded(ShadingBatch* batch, int64_t begin, int64_t end,
                                   Eigen::Matrix3Xf* colours) {
  std::vector<ShadingOp>& ops = batch->ops;
  const std::vector<ShadingTerm>& terms = batch->terms;
  const auto n = int64_t(ops.size());
  const int B = file_->block_size();
  if (sort_ && n > 1)
    Sort(
        &ops, &sorted_,
        [](const ShadingOp& op, const ReflectanceView& rv) { return BlockOf(rv, op.x, op.y); },
        false);
  const int64_t range = end - begin;
  const bool clamp = options_.clamp_negative;
  std::vector<int> used(scratch_.size(), 0);
  Chunks(n, [&](int64_t a, int64_t b, int t) {
    Scratch& s = scratch_[t];
    used[t] = 1;
    s.accum.assign(size_t(range) * 3, 0.f);
    double* folded = s.folded.data();
    const ReflectanceView* view = nullptr;
    int view_index = -1;
    for (int64_t i = a; i < b; ++i) {
      const ShadingOp& op = ops[i];
      CHECK(op.surfel >= begin && op.surfel < end);
      CHECK(size_t(op.first_term) + op.num_terms <= terms.size());
      if (op.view != view_index) {  // sorted: once per view and thread
        view = &file_->View(op.view);
        view_index = op.view;
      }
      const ReflectanceView& rv = *view;
      const ShadingTerm* op_terms = terms.data() + op.first_term;
      for (int k = 0; k < op.num_terms; ++k) CHECK(op_terms[k].lamp < rv.lamps());
      const Taps tp = BilinearTaps(rv, op.x, op.y);
      double rgb[3] = {0, 0, 0};
      double wsum = 0;
      int done = 0;  // taps handled (bit per tap)
      for (int tap = 0; tap < 4; ++tap) {
        if ((done >> tap & 1) || tp.w[tap] <= 0) continue;
        const int bx = tp.x[tap] / B, by = tp.y[tap] / B;
        int group = 0;  // the taps of this block
        for (int o = tap; o < 4; ++o)
          if (!(done >> o & 1) && tp.w[o] > 0 && tp.x[o] / B == bx && tp.y[o] / B == by)
            group |= 1 << o;
        done |= group;
        const int32_t slot = rv.Slot(bx, by);
        if (slot < 0) continue;
        const PcaBlock pb = rv.Block(slot);
        double mf[3];
        FoldTerms(pb, op_terms, op.num_terms, folded, mf);
        ++s.stats.decodes;
        for (int o = tap; o < 4; ++o) {
          if (!(group >> o & 1)) continue;
          double v[3];
          EvalFolded(pb, folded, mf, (tp.y[o] % B) * B + tp.x[o] % B, v);
          const double w = tp.w[o];
          rgb[0] += w * v[0];
          rgb[1] += w * v[1];
          rgb[2] += w * v[2];
          wsum += w;
          ++s.stats.taps;
        }
      }
      ++s.stats.ops;
      s.stats.terms += op.num_terms;
      if (wsum <= 0) {
        ++s.stats.unstored;
        continue;
      }
      float* acc = s.accum.data() + 3 * (op.surfel - begin);
      bool clamped = false;
      for (int c = 0; c < 3; ++c) {
        auto value = float(rgb[c] / wsum);
        if (clamp && value < 0) {
          value = 0;
          clamped = true;
        }
        acc[c] += value;
      }
      s.stats.clamped += clamped;
    }
  });
  ShadingStats total;
  for (size_t t = 0; t < scratch_.size(); ++t) {
    if (!used[t]) continue;
    total += scratch_[t].stats;
    const float* acc = scratch_[t].accum.data();
    float* out = colours->data() + 3 * begin;
    for (int64_t j = 0; j < 3 * range; ++j) out[j] += acc[j];
  }
  return total;
}

ShadingStats Shader::ExecutePerLamp(const ShadingBatch& batch, int64_t begin, int64_t end,
                                    Eigen::Matrix3Xf* colours) {
  const std::vector<ShadingOp>& ops = batch.ops;
  const auto num_ops = int64_t(ops.size());
  CHECK(num_ops < (int64_t(1) << 32));
  // Every term becomes its own look-up.
  std::vector<LampOp>& lamp_ops = lamp_ops_;
  lamp_ops.clear();
  for (int64_t j = 0; j < num_ops; ++j) {
    const ShadingOp& op = ops[j];
    CHECK(size_t(op.first_term) + op.num_terms <= batch.terms.size());
    for (int k = 0; k < op.num_terms; ++k) {
      const ShadingTerm& term = batch.terms[op.first_term + k];
      lamp_ops.push_back({op.surfel,
                          uint32_t(j),
                          op.view,
                          term.lamp,
                          op.x,
                          op.y,
                          {term.weight[0], term.weight[1], term.weight[2]}});
    }
  }
  const auto n = int64_t(lamp_ops.size());
  const int B = file_->block_size();
  if (sort_ && n > 1)
    Sort(
        &lamp_ops, &sorted_lamp_ops_,
        [](const LampOp& op, const ReflectanceView& rv) {
          return BlockOf(rv, op.x, op.y) * uint64_t(rv.lamps()) + op.lamp;
        },
        true);

  const auto mask = uint32_t(options_.cache_blocks - 1);
  const int samples = B * B * 3;
  std::vector<int> used(scratch_.size(), 0);
  // Per thread and operation: RGB and whether a term had a stored tap.
  Chunks(n, [&](int64_t a, int64_t b, int t) {
    Scratch& s = scratch_[t];
    used[t] = 1;
    s.accum.assign(size_t(num_ops) * 4, 0.f);
    LampWeight one{0, 1.f};
    const ReflectanceView* view = nullptr;
    int view_index = -1;
    for (int64_t i = a; i < b; ++i) {
      const LampOp& op = lamp_ops[i];
      CHECK(op.surfel >= begin && op.surfel < end);
      if (op.view != view_index) {
        view = &file_->View(op.view);
        view_index = op.view;
      }
      const ReflectanceView& rv = *view;
      CHECK(op.lamp < rv.lamps());
      // The block of one tap through the cache (decoded on a miss); null when not stored.
      auto block_data = [&](int bx, int by) -> const float* {
        const int32_t slot = rv.Slot(bx, by);
        if (slot < 0) return nullptr;
        const uint64_t tag = uint64_t(op.view) << 40 | uint64_t(slot) << 16 | op.lamp;
        const uint32_t line = Line(tag, mask);
        float* data = s.data.data() + size_t(line) * samples;
        if (s.tag[line] != tag) {
          one.lamp = op.lamp;
          rv.DecodeBlock(bx, by, {&one, 1}, data);
          s.tag[line] = tag;
          ++s.stats.decodes;
        }
        return data;
      };
      const Taps tp = BilinearTaps(rv, op.x, op.y);
      float rgb[3] = {0, 0, 0};
      float wsum = 0;
      for (int tap = 0; tap < 4; ++tap) {
        const float w = tp.w[tap];
        if (w <= 0) continue;
        const float* data = block_data(tp.x[tap] / B, tp.y[tap] / B);
        if (!data) continue;
        const float* px = data + 3 * ((tp.y[tap] % B) * B + tp.x[tap] % B);
        rgb[0] += w * px[0];
        rgb[1] += w * px[1];
        rgb[2] += w * px[2];
        wsum += w;
        ++s.stats.taps;
      }
      ++s.stats.terms;
      if (wsum <= 0) continue;
      float* acc = s.accum.data() + 4 * size_t(op.op);
      const float inv = 1.f / wsum;
      for (int c = 0; c < 3; ++c) acc[c] += op.weight[c] * rgb[c] * inv;
      acc[3] = 1;
    }
  });
  // Per operation, the threads' parts in thread order, then the clamp.
  ShadingStats total;
  for (size_t t = 0; t < scratch_.size(); ++t)
    if (used[t]) total += scratch_[t].stats;
  total.ops = num_ops;
  float* out = colours->data();
  for (int64_t j = 0; j < num_ops; ++j) {
    float rgb[4] = {0, 0, 0, 0};
    for (size_t t = 0; t < scratch_.size(); ++t) {
      if (!used[t]) continue;
      const float* acc = scratch_[t].accum.data() + 4 * j;
      for (int c = 0; c < 4; ++c) rgb[c] += acc[c];
    }
    if (rgb[3] == 0) {
      ++total.unstored;
      continue;
    }
    bool clamped = false;
    for (int c = 0; c < 3; ++c) {
      if (options_.clamp_negative && rgb[c] < 0) {
        rgb[c] = 0;
        clamped = true;
      }
      out[3 * size_t(ops[j].surfel) + c] += rgb[c];
    }
    total.clamped += clamped;
  }
  return total;
}

}  // namespace srf::render
