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
  ops += o.ops;
  taps += o.taps;
  decodes += o.decodes;
  unstored += o.unstored;
  return *this;
}

struct Shader::Scratch {
  std::vector<uint64_t> tag;  // per cache line: view << 40 | slot << 16 | lamp, ~0 when empty
  std::vector<float> data;    // per cache line: B*B*3 decoded samples
  std::vector<float> accum;   // 3 per surfel of the executed range
  ShadingStats stats;
};

Shader::Shader(const ReflectanceFile& file, ShadingOptions options)
    : file_(&file), options_(options) {
  CHECK_MSG(options_.Check().empty(), "{}", options_.Check());
  const int samples = file.block_size() * file.block_size() * 3;
  scratch_.resize(ThreadCount());
  for (Scratch& s : scratch_) {
    s.tag.assign(options_.cache_blocks, ~uint64_t(0));
    s.data.resize(size_t(options_.cache_blocks) * samples);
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

}  // namespace

ShadingStats Shader::Execute(std::vector<ShadingOp>* ops_in, int64_t begin, int64_t end,
                             Eigen::Matrix3Xf* colours) {
  std::vector<ShadingOp>& ops = *ops_in;
  CHECK(begin >= 0 && begin <= end && end <= colours->cols());
  const auto n = int64_t(ops.size());
  const int B = file_->block_size();
  const int views = file_->num_views();

  CHECK(n < (int64_t(1) << 32));  // an operation's index fits the low half of a sort key
  if (options_.order == ShadingOrder::kSorted && n > 1) {
    // Counting sort by view (stable), then each view's operations by (block, lamp, position).
    bucket_.assign(views + 1, 0);
    radix_scratch_.resize(ThreadCount());
    for (const ShadingOp& op : ops) {
      CHECK(op.view < views);
      ++bucket_[op.view + 1];
    }
    for (int v = 0; v < views; ++v) bucket_[v + 1] += bucket_[v];
    order_.resize(n);
    {
      std::vector<int64_t> next(bucket_.begin(), bucket_.end() - 1);
      for (int64_t i = 0; i < n; ++i) order_[next[ops[i].view]++] = uint32_t(i);
    }
    // Inside a view, (block, lamp) as one key k = block · lamps + lamp in the high 32 bits above
    // the operation's index, so a sort of the 64-bit words orders by (block, lamp, index): a
    // total order, the result independent of the sort's stability.
    keys_.resize(n);
    ParallelFor(views, [&](int64_t v, int t) {
      const int64_t a = bucket_[v], b = bucket_[v + 1];
      if (a == b) return;
      const ReflectanceView& rv = file_->View(int(v));
      const uint64_t lamps = uint64_t(rv.lamps());
      const uint64_t max_key = uint64_t(rv.blocks_x()) * uint64_t(rv.blocks_y()) * lamps;
      CHECK_MSG(max_key <= (uint64_t(1) << 32), "view {}: {} blocks x lamps", v, max_key);
      for (int64_t j = a; j < b; ++j) {
        const ShadingOp& op = ops[order_[j]];
        const int x = int(std::clamp(std::floor(op.x), 0.f, float(rv.width() - 1)));
        const int y = int(std::clamp(std::floor(op.y), 0.f, float(rv.height() - 1)));
        const uint64_t block = uint64_t(y / B) * rv.blocks_x() + uint64_t(x / B);
        keys_[j] = (block * lamps + op.lamp) << 32 | order_[j];
      }
      SortKeys(keys_.data() + a, b - a, max_key, &radix_scratch_[t]);
    });
    sorted_.resize(n);
    ParallelFor(n, [&](int64_t j) { sorted_[j] = ops[uint32_t(keys_[j])]; });
    ops.swap(sorted_);
  }

  const uint32_t mask = uint32_t(options_.cache_blocks - 1);
  const int samples = B * B * 3;
  const int64_t range = end - begin;
  for (Scratch& s : scratch_) s.stats = {};
  std::vector<int> used(scratch_.size(), 0);
  ParallelForChunks(n, [&](int64_t a, int64_t b, int t) {
    Scratch& s = scratch_[t];
    used[t] = 1;
    s.accum.assign(size_t(range) * 3, 0.f);
    LampWeight one{0, 1.f};
    const ReflectanceView* view = nullptr;
    int view_index = -1;
    for (int64_t i = a; i < b; ++i) {
      const ShadingOp& op = ops[i];
      CHECK(op.surfel >= begin && op.surfel < end);
      if (op.view != view_index) {  // sorted: once per view and thread
        view = &file_->View(op.view);
        view_index = op.view;
      }
      const ReflectanceView& rv = *view;
      CHECK(op.lamp < rv.lamps());
      // Clamped before the conversion to int: a position far outside the image reads its edge.
      const float fx0 = std::clamp(std::floor(op.x), -1.f, float(rv.width()));
      const float fy0 = std::clamp(std::floor(op.y), -1.f, float(rv.height()));
      const float ax = std::clamp(op.x - fx0, 0.f, 1.f), ay = std::clamp(op.y - fy0, 0.f, 1.f);
      const int x0 = int(fx0), y0 = int(fy0);
      float rgb[3] = {0, 0, 0};
      float wsum = 0;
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
      const int xa = std::clamp(x0, 0, rv.width() - 1), xb = std::clamp(x0 + 1, 0, rv.width() - 1);
      const int ya = std::clamp(y0, 0, rv.height() - 1),
                yb = std::clamp(y0 + 1, 0, rv.height() - 1);
      const float* same = nullptr;  // all four taps in one block: one cache look-up
      if (xa / B == xb / B && ya / B == yb / B) {
        same = block_data(xa / B, ya / B);
        if (!same) {
          ++s.stats.ops;
          ++s.stats.unstored;
          continue;
        }
      }
      for (int tap = 0; tap < 4; ++tap) {
        const int dx = tap & 1, dy = tap >> 1;
        const float w = (dx ? ax : 1 - ax) * (dy ? ay : 1 - ay);
        if (w <= 0) continue;
        const int x = dx ? xb : xa, y = dy ? yb : ya;
        const float* data = same ? same : block_data(x / B, y / B);
        if (!data) continue;
        const float* px = data + 3 * ((y % B) * B + x % B);
        rgb[0] += w * px[0];
        rgb[1] += w * px[1];
        rgb[2] += w * px[2];
        wsum += w;
        ++s.stats.taps;
      }
      ++s.stats.ops;
      if (wsum <= 0) {
        ++s.stats.unstored;
        continue;
      }
      float* acc = s.accum.data() + 3 * (op.surfel - begin);
      const float inv = 1.f / wsum;
      for (int c = 0; c < 3; ++c) acc[c] += op.weight[c] * rgb[c] * inv;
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
  ops.clear();
  return total;
}

}  // namespace srf::render
