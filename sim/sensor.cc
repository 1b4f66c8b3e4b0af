#include "sim/sensor.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <map>
#include <mutex>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "core/error.h"
#include "core/parallel.h"

namespace srf::sim {
namespace {

// xoshiro256** (Blackman and Vigna 2018), seeded by SplitMix64: fast and the same everywhere.
class Rng {
 public:
  explicit Rng(uint64_t seed) {
    for (auto& w : s_) {
      seed += 0x9E3779B97F4A7C15ull;
      w = MixSeed(seed, 0);
    }
  }
  uint64_t Next() {
    const uint64_t r = Rotl(s_[1] * 5, 7) * 9, t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return r;
  }
  double Uniform() { return (Next() >> 11) * 0x1.0p-53; }  // [0, 1)
  // Box-Muller (1958), both of its outputs: the radius sqrt(-2 ln u) and angle 2 pi v of two
  // uniforms give two independent standard normals, r cos and r sin; the second is kept for the
  // next call, so a sample's shot and read noise cost one log and one sincos between them, not
  // two of each. 1 - u keeps the log finite.
  double Normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u = 1.0 - Uniform(), v = Uniform();
    const double r = std::sqrt(-2 * std::log(u)), a = 6.283185307179586 * v;
    spare_ = r * std::sin(a);
    has_spare_ = true;
    return r * std::cos(a);
  }
  // Poisson: Knuth's product method for small means, the normal approximation above 40, where
  // its error is far below the read noise.
  double Poisson(double mean) {
    if (mean <= 0) return 0;
    if (mean > 40) return std::max(0.0, std::round(mean + std::sqrt(mean) * Normal()));
    const double l = std::exp(-mean);
    double k = 0, p = Uniform();
    while (p > l) {
      ++k;
      p *= Uniform();
    }
    return k;
  }

 private:
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
  double spare_ = 0;  // Normal's second output
  bool has_spare_ = false;
};

}  // namespace

uint64_t MixSeed(uint64_t a, uint64_t b) {
  uint64_t z = a ^ (b + 0x9E3779B97F4A7C15ull + (a << 6) + (a >> 2));
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

std::string SensorConfig::Check() const {
  if (!(electrons_per_radiance_s > 0)) return "electrons_per_radiance_s must be positive";
  if (!(full_well_e > 0)) return "full_well_e must be positive";
  if (!(read_noise_e >= 0)) return "read_noise_e must be non-negative";
  if (!(black_level >= 0 && black_level < 0.5)) return "black_level must be in [0, 0.5)";
  if (response == ResponseKind::kGamma && !(gamma > 0.1 && gamma < 10))
    return "gamma must be in (0.1, 10)";
  if (response == ResponseKind::kTable) {
    if (table_x.size() < 2 || table_x.size() != table_y.size())
      return "response table needs x and y lists of the same length, at least 2";
    if (table_x.front() != 0 || table_y.front() != 0 || table_x.back() != 1 || table_y.back() != 1)
      return "response table must run from (0, 0) to (1, 1)";
    for (size_t i = 1; i < table_x.size(); ++i)
      if (!(table_x[i] > table_x[i - 1]) || !(table_y[i] > table_y[i - 1]))
        return "response table must be strictly increasing in x and y";
  }
  return {};
}

bool ParsePixelFormat(const std::string& name, PixelFormatInfo* info) {
  static const std::pair<const char*, PixelFormatInfo> kFormats[] = {
      {"Mono8", {SampleLayout::kMono, 8}},       {"Mono16", {SampleLayout::kMono, 16}},
      {"RGB8", {SampleLayout::kRgb, 8}},         {"RGB16", {SampleLayout::kRgb, 16}},
      {"BayerRG8", {SampleLayout::kBayerRG, 8}}, {"BayerGB8", {SampleLayout::kBayerGB, 8}},
      {"BayerGR8", {SampleLayout::kBayerGR, 8}}, {"BayerBG8", {SampleLayout::kBayerBG, 8}}};
  for (const auto& [n, f] : kFormats)
    if (name == n) {
      *info = f;
      return true;
    }
  return false;
}

struct Sensor::Steps {
  static constexpr int kCells = 1 << 16;  // a dark frame's signals near 0 span few DN a cell
  struct Cell {
    uint16_t first, last;  // the DN at a cell's first x, and the most below its end
  };
  std::vector<double> step;  // step[k]: the least x whose DN exceeds k
  std::vector<Cell> cells;
};

namespace {

// The next double above a positive x, and the one below.
double Up(double x) { return std::nextafter(x, std::numeric_limits<double>::infinity()); }
double Down(double x) { return std::nextafter(x, 0.0); }

// The least x in (0, 1] with dn(x) > k, given dn non-decreasing; +infinity where dn(1) <= k.
// Starts from the inverse curve's guess and walks to the exact double; bisects over the doubles'
// bit patterns (ordered as the values are, for positive doubles) when the guess is far.
template <class DnOf>
double LeastAbove(const DnOf& dn, double k, double guess) {
  const double tiny = std::numeric_limits<double>::denorm_min();
  if (dn(tiny) > k) return 0;
  if (dn(1.0) <= k) return std::numeric_limits<double>::infinity();
  double x = std::clamp(guess, tiny, 1.0);
  for (int i = 0; i < 64; ++i) {
    if (dn(x) <= k) {
      x = Up(x);
    } else if (x > tiny && dn(Down(x)) > k) {
      x = Down(x);
    } else {
      return x;
    }
  }
  auto lo = std::bit_cast<uint64_t>(tiny), hi = std::bit_cast<uint64_t>(1.0);  // dn(hi) > k
  while (hi - lo > 1) {
    const uint64_t mid = lo + (hi - lo) / 2;
    (dn(std::bit_cast<double>(mid)) > k ? hi : lo) = mid;
  }
  return std::bit_cast<double>(hi);
}

}  // namespace

Sensor::Sensor(SensorConfig config, int bit_depth)
    : config_(std::move(config)), bit_depth_(bit_depth) {
  CHECK_MSG(config_.Check().empty(), "{}", config_.Check());
  CHECK(bit_depth >= 1 && bit_depth <= 16);
  max_dn_ = double((1 << bit_depth) - 1);
  // One table per curve, black level and depth, for the process's lifetime (a handful).
  static std::mutex mutex;
  static std::map<std::string, std::shared_ptr<const Steps>> tables;
  const std::string key = fmt::format(
      "{}|{:a}|{:a}|{}|{:a}|{:a}", int(config_.response), config_.gamma, config_.black_level,
      bit_depth, fmt::join(config_.table_x, ","), fmt::join(config_.table_y, ","));
  const std::lock_guard<std::mutex> lock(mutex);
  auto& table = tables[key];
  if (!table) {
    auto s = std::make_shared<Steps>();
    const int steps = int(max_dn_);
    s->step.resize(size_t(steps));
    const double black = BlackDn(), span = max_dn_ - black;
    const auto dn = [this](double x) { return DnOfSignal(x); };
    for (int k = 0; k < steps; ++k)
      s->step[size_t(k)] = LeastAbove(dn, k, InverseResponse((k + 0.5 - black) / span));
    s->cells.resize(Steps::kCells);
    for (int c = 0; c < Steps::kCells; ++c) {
      const double x0 = double(c) / Steps::kCells, x1 = double(c + 1) / Steps::kCells;
      // DN(x) = the number of steps at or below x; for x in [x0, x1) it lies in [first, last].
      s->cells[size_t(c)].first =
          uint16_t(std::upper_bound(s->step.begin(), s->step.end(), x0) - s->step.begin());
      s->cells[size_t(c)].last =
          uint16_t(std::lower_bound(s->step.begin(), s->step.end(), x1) - s->step.begin());
    }
    table = std::move(s);
  }
  steps_ = table;
}

double Sensor::DnOfSignal(double x) const {
  const double black = BlackDn();
  const double v = black + Response(std::min(x, 1.0)) * (max_dn_ - black);
  return std::clamp(std::round(v), 0.0, max_dn_);
}

double Sensor::DnOfSignalFromTable(double x) const {
  if (!(x > 0 && x < 1)) return DnOfSignal(x);  // below zero R is the identity; above, 1
  const Steps& s = *steps_;
  const Steps::Cell cell = s.cells[size_t(x * Steps::kCells)];
  const double* b = s.step.data() + cell.first;
  const double* e = s.step.data() + cell.last;
  return double(std::upper_bound(b, e, x) - s.step.data());
}

double Sensor::Response(double x) const {
  if (x <= 0) return x;
  x = std::min(x, 1.0);
  switch (config_.response) {
    case ResponseKind::kLinear:
      return x;
    case ResponseKind::kGamma:
      return std::pow(x, 1.0 / config_.gamma);
    case ResponseKind::kTable: {
      const auto& tx = config_.table_x;
      const auto& ty = config_.table_y;
      const size_t k = std::upper_bound(tx.begin(), tx.end(), x) - tx.begin();
      if (k >= tx.size()) return 1.0;
      const double f = (x - tx[k - 1]) / (tx[k] - tx[k - 1]);
      return ty[k - 1] + f * (ty[k] - ty[k - 1]);
    }
  }
  return x;
}

double Sensor::InverseResponse(double y) const {
  if (y <= 0) return y;
  y = std::min(y, 1.0);
  switch (config_.response) {
    case ResponseKind::kLinear:
      return y;
    case ResponseKind::kGamma:
      return std::pow(y, config_.gamma);
    case ResponseKind::kTable: {
      const auto& tx = config_.table_x;
      const auto& ty = config_.table_y;
      const size_t k = std::upper_bound(ty.begin(), ty.end(), y) - ty.begin();
      if (k >= ty.size()) return 1.0;
      const double f = (y - ty[k - 1]) / (ty[k] - ty[k - 1]);
      return tx[k - 1] + f * (tx[k] - tx[k - 1]);
    }
  }
  return y;
}

double Sensor::ExpectedDn(double radiance, double exposure_s, double gain_db) const {
  const double x = radiance * config_.electrons_per_radiance_s * exposure_s *
                   std::pow(10.0, gain_db / 20) / config_.full_well_e;
  const double black = BlackDn();
  return std::clamp(black + Response(std::min(x, 1.0)) * (max_dn_ - black), 0.0, max_dn_);
}

double Sensor::RadianceFromDn(double dn, double exposure_s, double gain_db) const {
  const double black = BlackDn();
  const double x = InverseResponse((dn - black) / (max_dn_ - black));
  return x * config_.full_well_e /
         (config_.electrons_per_radiance_s * exposure_s * std::pow(10.0, gain_db / 20));
}

double Sensor::RadianceSigma(double radiance, double exposure_s, double gain_db) const {
  const double g = std::pow(10.0, gain_db / 20);
  const double e = radiance * config_.electrons_per_radiance_s * exposure_s;
  // One DN near this signal, in electrons: the response's slope maps DN back to signal.
  const double x = e * g / config_.full_well_e;
  const double h = 1e-4;
  const double slope = (Response(std::min(1.0, x + h)) - Response(std::max(0.0, x - h))) /
                       (std::min(1.0, x + h) - std::max(0.0, x - h));
  const double dn_in_e = config_.full_well_e / (g * slope * (max_dn_ - BlackDn()));
  const double var = (config_.shot_noise ? e : 0) + config_.read_noise_e * config_.read_noise_e +
                     dn_in_e * dn_in_e / 12;
  return std::sqrt(var) / (config_.electrons_per_radiance_s * exposure_s);
}

cv::Mat Sensor::ExposeRaw(const Image& radiance, double exposure_s, double gain_db,
                          const PixelFormatInfo& format, uint64_t seed) const {
  CHECK(radiance.channels == 3);
  const int w = radiance.width, h = radiance.height;
  const double to_e = config_.electrons_per_radiance_s * exposure_s;
  const double to_x = std::pow(10.0, gain_db / 20) / config_.full_well_e;
  const bool mono = format.layout == SampleLayout::kMono;
  const bool bayer = !mono && format.layout != SampleLayout::kRgb;
  // Bayer: which colour channel (0 R, 1 G, 2 B) sits at (x & 1, y & 1), per GenICam's naming
  // (the first two letters are the first row).
  int cfa[2][2] = {{0, 1}, {1, 2}};
  switch (format.layout) {
    case SampleLayout::kBayerGB:
      cfa[0][0] = 1, cfa[0][1] = 2, cfa[1][0] = 0, cfa[1][1] = 1;
      break;
    case SampleLayout::kBayerGR:
      cfa[0][0] = 1, cfa[0][1] = 0, cfa[1][0] = 2, cfa[1][1] = 1;
      break;
    case SampleLayout::kBayerBG:
      cfa[0][0] = 2, cfa[0][1] = 1, cfa[1][0] = 1, cfa[1][1] = 0;
      break;
    default:
      break;
  }
  const int channels = (mono || bayer) ? 1 : 3;
  cv::Mat dn(h, w, CV_MAKETYPE(CV_32F, channels));
  ParallelFor(h, [&](int64_t y) {
    Rng rng(MixSeed(seed, uint64_t(y)));
    float* out = dn.ptr<float>(int(y));
    for (int x = 0; x < w; ++x) {
      const float* L = &radiance.data[(size_t(y) * w + x) * 3];
      for (int c = 0; c < channels; ++c) {
        double l;
        if (mono)
          l = 0.2126 * L[0] + 0.7152 * L[1] + 0.0722 * L[2];  // Rec. 709 luminance
        else if (bayer)
          l = L[cfa[y & 1][x & 1]];
        else
          l = L[2 - c];  // BGR order
        const double mean_e = std::max(0.0, l) * to_e;
        double e = config_.shot_noise ? rng.Poisson(mean_e) : mean_e;
        e += config_.read_noise_e * rng.Normal();
        out[x * channels + c] = float(DnOfSignalFromTable(e * to_x));
      }
    }
  });
  const int depth = format.container_bits == 8 ? CV_8U : CV_16U;
  cv::Mat result;
  dn.convertTo(result, CV_MAKETYPE(depth, channels));
  return result;
}

cv::Mat Sensor::Expose(const Image& radiance, double exposure_s, double gain_db,
                       const PixelFormatInfo& format, uint64_t seed) const {
  cv::Mat result = ExposeRaw(radiance, exposure_s, gain_db, format, seed);
  if (format.layout != SampleLayout::kMono && format.layout != SampleLayout::kRgb) {
    // OpenCV names a Bayer pattern by the second row's second and third pixels, so GenICam's
    // BayerRG is OpenCV's BayerBG, and so on.
    int code = cv::COLOR_BayerBG2BGR;
    if (format.layout == SampleLayout::kBayerGB) code = cv::COLOR_BayerGR2BGR;
    if (format.layout == SampleLayout::kBayerGR) code = cv::COLOR_BayerGB2BGR;
    if (format.layout == SampleLayout::kBayerBG) code = cv::COLOR_BayerRG2BGR;
    cv::Mat bgr;
    cv::cvtColor(result, bgr, code);
    result = bgr;
  }
  return result;
}

}  // namespace srf::sim
