#include "acquire/hdr.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include <fmt/format.h>
#include <Eigen/Dense>
#include <nlohmann/json.hpp>
#include <opencv2/core/hal/hal.hpp>

#include "core/check.h"
#include "core/error.h"
#include "core/parallel.h"

namespace srf::acquire {
namespace {

int MaxValue(const cv::Mat& m) { return m.depth() == CV_8U ? 255 : 65535; }

// Hat weight over [black, sat], 1 at the centre, exactly 0 at and beyond both ends.
std::vector<double> HatWeights(int levels, int black, int sat) {
  std::vector<double> w(levels, 0.0);
  const double half = 0.5 * (sat - black);
  for (int z = black + 1; z < sat && z < levels; ++z) w[z] = std::min(z - black, sat - z) / half;
  return w;
}

int SaturationOf(const HdrOptions& o, const cv::Mat& m) {
  return o.saturation_level >= 0 ? o.saturation_level : MaxValue(m);
}

void CheckBracket(const Bracket& b, const std::string& what) {
  if (b.images.size() < 2 || b.images.size() != b.exposure_s.size())
    throw InputError(what, "exposures",
                     fmt::format("expected at least two images with one exposure time each, got {} "
                                 "images and {} times",
                                 b.images.size(), b.exposure_s.size()));
  const cv::Mat& first = b.images[0];
  for (size_t j = 0; j < b.images.size(); ++j) {
    const cv::Mat& m = b.images[j];
    if (m.empty() || m.size() != first.size() || m.type() != first.type() ||
        (m.depth() != CV_8U && m.depth() != CV_16U) || (m.channels() != 1 && m.channels() != 3))
      throw InputError(what, fmt::format("images[{}]", j),
                       "expected 8- or 16-bit images with 1 or 3 channels, all of one size");
    if (!(b.exposure_s[j] > 0) || !std::isfinite(b.exposure_s[j]))
      throw InputError(what, fmt::format("exposure_s[{}]", j), "expected a positive time");
  }
}

inline int Sample(const cv::Mat& m, int y, int x, int c) {
  const int ch = m.channels();
  return m.depth() == CV_8U ? m.ptr<uint8_t>(y)[x * ch + c] : m.ptr<uint16_t>(y)[x * ch + c];
}

}  // namespace

std::string HdrOptions::Check() const {
  if (black_level < 0) return "black_level: expected >= 0";
  if (saturation_level >= 0 && saturation_level <= black_level + 2)
    return "saturation_level: expected a level above black_level + 2";
  if (!(lambda >= 0)) return "lambda: expected >= 0";
  if (samples < 10) return "samples: expected at least 10";
  return {};
}

ResponseCurve ResponseCurve::Linear(int levels, int channels, int black, int sat) {
  ResponseCurve r;
  r.levels = levels;
  r.black_level = black;
  r.saturation_level = sat;
  r.log_inverse.assign(channels, std::vector<double>(levels));
  for (int z = 0; z < levels; ++z) {
    // Levels at or below black get the value of black + 0.5 (never -inf); they weigh 0 anyway.
    const double v = std::max(0.5, double(z - black)) / double(sat - black);
    for (auto& g : r.log_inverse) g[z] = std::log(v);
  }
  return r;
}

namespace {

// The normal equations of Debevec and Malik's least squares, solved through a Schur complement
// on whichever block is smaller: with G banded and D diagonal, eliminating u leaves the dense
// levels x levels system (G - B D^-1 B^T) g = r_g - B D^-1 r_u; eliminating g (a banded LDL^T
// of G) leaves the dense samples x samples one (D - B^T G^-1 B) u = r_u - B^T G^-1 r_g. Either is
// one dense Cholesky, where a general sparse factorisation of the whole system fills in to the
// same dense block without the dense kernels.
class SchurSystem {
 public:
  SchurSystem(int levels, int samples)
      : L_(levels),
        P_(samples),
        a_(levels, 0.0),
        b_(levels, 0.0),
        c_(levels, 0.0),
        rg_(levels, 0.0),
        d_(samples, 1e-12),
        ru_(samples, 0.0),
        cols_(samples) {}
  // A data row w (g(z) - u_i) = w ln dt.
  void AddData(int z, int i, double w, double log_dt) {
    const double w2 = w * w;
    a_[z] += w2;
    d_[i] += w2;
    rg_[z] += w2 * log_dt;
    ru_[i] -= w2 * log_dt;
    auto& col = cols_[i];
    for (auto& e : col)
      if (e.first == z) {
        e.second -= w2;
        return;
      }
    col.emplace_back(z, -w2);
  }
  void AddToDiagonal(int z, double v) { a_[z] += v; }
  // A row s (g(z-1) - 2 g(z) + g(z+1)) = 0.
  void AddSecondDifference(int z, double s) {
    const double s2 = s * s;
    a_[z - 1] += s2;
    a_[z] += 4 * s2;
    a_[z + 1] += s2;
    b_[z - 1] -= 2 * s2;
    b_[z] -= 2 * s2;
    c_[z - 1] += s2;
  }
  // x = [g; u]. False when the system is not positive definite.
  bool Solve(Eigen::VectorXd* x) {
    x->resize(L_ + P_);
    return L_ <= P_ ? SolveForLevels(x) : SolveForSamples(x);
  }

 private:
  bool SolveForLevels(Eigen::VectorXd* x) {
    Eigen::MatrixXd S = Eigen::MatrixXd::Zero(L_, L_);
    Eigen::VectorXd r = Eigen::Map<const Eigen::VectorXd>(rg_.data(), L_);
    for (int z = 0; z < L_; ++z) {
      S(z, z) = a_[z];
      if (z + 1 < L_) S(z + 1, z) = b_[z];
      if (z + 2 < L_) S(z + 2, z) = c_[z];
    }
    for (int i = 0; i < P_; ++i) {
      const double inv = 1.0 / d_[i];
      for (const auto& [z1, v1] : cols_[i]) {
        r[z1] -= v1 * inv * ru_[i];
        for (const auto& [z2, v2] : cols_[i])
          if (z2 >= z1) S(z2, z1) -= v1 * v2 * inv;
      }
    }
    const Eigen::LLT<Eigen::MatrixXd> llt(S);
    if (llt.info() != Eigen::Success) return false;
    x->head(L_) = llt.solve(r);
    for (int i = 0; i < P_; ++i) {
      double v = ru_[i];
      for (const auto& [z, b] : cols_[i]) v -= b * (*x)[z];
      (*x)[L_ + i] = v / d_[i];
    }
    return true;
  }

  // G = M diag(e) M^T with M unit lower banded: m1 below the diagonal, m2 two below.
  bool FactorBand() {
    e_.assign(L_, 0.0);
    m1_.assign(L_, 0.0);
    m2_.assign(L_, 0.0);
    for (int z = 0; z < L_; ++z) {
      double e = a_[z];
      if (z >= 1) e -= m1_[z - 1] * m1_[z - 1] * e_[z - 1];
      if (z >= 2) e -= m2_[z - 2] * m2_[z - 2] * e_[z - 2];
      if (!(e > 0)) return false;
      e_[z] = e;
      if (z + 1 < L_) m1_[z] = (b_[z] - (z >= 1 ? m2_[z - 1] * m1_[z - 1] * e_[z - 1] : 0.0)) / e;
      if (z + 2 < L_) m2_[z] = c_[z] / e;
    }
    return true;
  }
  // Solves G X = X in place for the rows of a row-major levels x k block, all columns at once.
  void SolveBand(double* X, int k) const {
    for (int z = 1; z < L_; ++z) {
      double* row = X + size_t(z) * k;
      const double* p1 = row - k;
      const double f1 = m1_[z - 1];
      for (int q = 0; q < k; ++q) row[q] -= f1 * p1[q];
      if (z >= 2) {
        const double* p2 = row - 2 * k;
        const double f2 = m2_[z - 2];
        for (int q = 0; q < k; ++q) row[q] -= f2 * p2[q];
      }
    }
    for (int z = 0; z < L_; ++z) {
      double* row = X + size_t(z) * k;
      const double inv = 1.0 / e_[z];
      for (int q = 0; q < k; ++q) row[q] *= inv;
    }
    for (int z = L_ - 2; z >= 0; --z) {
      double* row = X + size_t(z) * k;
      const double* n1 = row + k;
      const double f1 = m1_[z];
      for (int q = 0; q < k; ++q) row[q] -= f1 * n1[q];
      if (z + 2 < L_) {
        const double* n2 = row + 2 * k;
        const double f2 = m2_[z];
        for (int q = 0; q < k; ++q) row[q] -= f2 * n2[q];
      }
    }
  }
  bool SolveForSamples(Eigen::VectorXd* x) {
    if (!FactorBand()) return false;
    // Y = G^-1 [B r_g], row-major: levels x (samples + 1).
    const int k = P_ + 1;
    std::vector<double> Y(size_t(L_) * k, 0.0);
    for (int i = 0; i < P_; ++i)
      for (const auto& [z, b] : cols_[i]) Y[size_t(z) * k + i] = b;
    for (int z = 0; z < L_; ++z) Y[size_t(z) * k + P_] = rg_[z];
    SolveBand(Y.data(), k);
    // S = D - B^T G^-1 B and its right-hand side r_u - B^T G^-1 r_g.
    Eigen::MatrixXd S(P_, P_);
    Eigen::VectorXd r(P_);
    std::vector<double> acc(k);
    for (int i = 0; i < P_; ++i) {
      std::fill(acc.begin(), acc.end(), 0.0);
      for (const auto& [z, b] : cols_[i]) {
        const double* row = &Y[size_t(z) * k];
        for (int q = 0; q < k; ++q) acc[q] += b * row[q];
      }
      for (int q = 0; q < P_; ++q) S(q, i) = -acc[q];
      S(i, i) += d_[i];
      r[i] = ru_[i] - acc[P_];
    }
    const Eigen::LLT<Eigen::MatrixXd> llt(S);
    if (llt.info() != Eigen::Success) return false;
    const Eigen::VectorXd u = llt.solve(r);
    // g = G^-1 (r_g - B u).
    std::vector<double> g(rg_);
    for (int i = 0; i < P_; ++i)
      for (const auto& [z, b] : cols_[i]) g[z] -= b * u[i];
    SolveBand(g.data(), 1);
    for (int z = 0; z < L_; ++z) (*x)[z] = g[z];
    x->tail(P_) = u;
    return true;
  }

  int L_, P_;
  std::vector<double> a_, b_, c_, rg_;  // G's diagonal, first and second off-diagonal; r_g
  std::vector<double> d_, ru_;          // D's diagonal; r_u
  std::vector<std::vector<std::pair<int, double>>> cols_;  // B's columns: (level, value)
  std::vector<double> e_, m1_, m2_;
};

}  // namespace

ResponseCurve RecoverResponse(const std::vector<Bracket>& brackets, const HdrOptions& options) {
  CHECK(options.Check().empty());
  if (brackets.empty()) throw InputError("<brackets>", "", "expected at least one bracket");
  for (size_t b = 0; b < brackets.size(); ++b)
    CheckBracket(brackets[b], fmt::format("bracket {}", b));
  const cv::Mat& ref = brackets[0].images[0];
  const int channels = ref.channels();
  const int sat = SaturationOf(options, ref);
  const int black = options.black_level;
  const int levels = sat + 1;
  const std::vector<double> w = HatWeights(levels, black, sat);

  // Samples: pixels that are well exposed in at least one exposure, stratified by their value in
  // the exposure where they are best exposed, so the whole range of g gets data.
  struct Pick {
    int bracket, y, x;
  };
  std::vector<Pick> candidates;
  std::mt19937_64 rng(options.seed);
  for (int b = 0; b < int(brackets.size()); ++b) {
    const auto& br = brackets[b];
    const int step =
        std::max(1, int(std::sqrt(double(br.images[0].total()) / (8.0 * options.samples))));
    for (int y = step / 2; y < br.images[0].rows; y += step)
      for (int x = step / 2; x < br.images[0].cols; x += step) {
        bool usable = false;
        for (const auto& im : br.images)
          for (int c = 0; c < channels; ++c) usable |= w[std::min(Sample(im, y, x, c), sat)] > 0.2;
        if (usable) candidates.push_back({b, y, x});
      }
  }
  if (candidates.size() < 10)
    throw InputError("<brackets>", "",
                     "fewer than 10 usable pixels: every pixel is black or saturated");
  std::shuffle(candidates.begin(), candidates.end(), rng);
  if (int(candidates.size()) > options.samples) candidates.resize(options.samples);
  const int P = int(candidates.size());

  ResponseCurve curve;
  curve.levels = levels;
  curve.black_level = black;
  curve.saturation_level = sat;
  const double smooth_scale = options.lambda * std::pow(levels / 256.0, 2);
  const int mid = (black + sat) / 2;
  for (int c = 0; c < channels; ++c) {
    // The normal equations of the least squares in blocks, unknowns g (levels) and u = ln E
    // (samples): [G B; B^T D] [g; u] = [r_g; r_u]. G is pentadiagonal (the smoothness rows, the
    // g(mid) = 0 row, and each data row's w^2 on its level), D diagonal (each sample's sum of w^2
    // and a ridge of 1e-12, which keeps a sample without equations at u = 0), and B holds
    // -w^2 at (level, sample) for each data row.
    SchurSystem sys(levels, P);
    for (int i = 0; i < P; ++i) {
      const auto& br = brackets[candidates[i].bracket];
      for (size_t j = 0; j < br.images.size(); ++j) {
        const int z = std::min(Sample(br.images[j], candidates[i].y, candidates[i].x, c), sat);
        if (w[z] <= 0) continue;
        sys.AddData(z, i, w[z], std::log(br.exposure_s[j]));
      }
    }
    sys.AddToDiagonal(mid, 1.0);
    // Smoothness over every level; a small floor on the weight keeps levels outside the data
    // determined (they extrapolate smoothly instead of making the system singular).
    for (int z = 1; z + 1 < levels; ++z)
      sys.AddSecondDifference(z, smooth_scale * std::max(w[z], 0.02));
    Eigen::VectorXd x;
    if (!sys.Solve(&x))
      throw RuntimeError("response recovery: the least-squares system is singular");
    std::vector<double> g(levels);
    for (int z = 0; z < levels; ++z) g[z] = x[z];
    // g must increase over the usable range; a response that does not is a failed recovery.
    for (int z = black + 2; z < sat; ++z)
      if (!std::isfinite(g[z])) throw RuntimeError("response recovery produced non-finite values");
    curve.log_inverse.push_back(std::move(g));
  }
  return curve;
}

namespace {

// One exposure's contribution at a level of a channel: w(z) (g(z) - ln dt) and w(z). A table of
// these per exposure, laid out [z * channels + c], makes a sample cost one load and two adds per
// exposure: ln E = sum w (g - ln dt) / sum w.
struct Term {
  float wg, w;
};

// The merge of rows [y0, y1) for sample type T and kChannels (1 or 3) channels: per row the sums
// over the exposures, then one division and one exp per sample (OpenCV's vectorised div32f and
// exp32f) and, only in a row where some sample had no usable exposure, the clamp and the flag.
template <typename T, int kChannels>
void MergeRows(const Bracket& bracket, const std::vector<std::vector<Term>>& terms, int levels,
               int sat, const std::vector<float>& clamp, int y0, int y1, HdrResult* out,
               int64_t* saturated, int64_t* black) {
  constexpr int C = kChannels;
  const int n = int(bracket.images.size());
  const int cols = bracket.images[0].cols;
  const int top = levels - 1;
  const int row_samples = cols * C;
  std::vector<const T*> rows(n);
  std::vector<const Term*> table(n);
  for (int j = 0; j < n; ++j) table[j] = terms[j].data();
  std::vector<float> log_e(row_samples), den(row_samples), e(row_samples);
  const double one = 1.0;
  for (int y = y0; y < y1; ++y) {
    for (int j = 0; j < n; ++j) rows[j] = bracket.images[j].ptr<T>(y);
    // Exposure by exposure over the row, so every sample's sums are independent of the next's.
    for (int x = 0; x < cols; ++x)
      for (int c = 0; c < C; ++c) {
        const int i = x * C + c;
        const Term t = table[0][std::min(int(rows[0][i]), top) * C + c];
        log_e[i] = t.wg;
        den[i] = t.w;
      }
    for (int j = 1; j < n; ++j) {
      const T* src = rows[j];
      const Term* tj = table[j];
      for (int x = 0; x < cols; ++x)
        for (int c = 0; c < C; ++c) {
          const int i = x * C + c;
          const Term t = tj[std::min(int(src[i]), top) * C + c];
          log_e[i] += t.wg;
          den[i] += t.w;
        }
    }
    bool unusable = false;
    for (int i = 0; i < row_samples; ++i) unusable |= den[i] == 0;
    // Where den is 0 the quotient is not finite; those samples are overwritten below.
    const size_t step = size_t(row_samples) * sizeof(float);
    cv::hal::div32f(log_e.data(), step, den.data(), step, log_e.data(), step, row_samples, 1,
                    const_cast<double*>(&one));
    cv::hal::exp32f(log_e.data(), e.data(), row_samples);
    uint8_t* flags = out->flags.ptr<uint8_t>(y);
    float* dst = &out->radiance.data[size_t(y) * size_t(row_samples)];
    for (int x = 0; x < cols; ++x) {
      // Output RGB from OpenCV's BGR.
      if constexpr (C == 3) {
        dst[3 * x] = e[3 * x + 2];
        dst[3 * x + 1] = e[3 * x + 1];
        dst[3 * x + 2] = e[3 * x];
      } else {
        dst[x] = e[x];
      }
    }
    if (!unusable) continue;
    // A sample without a usable exposure: clamped when some exposure saturated it, else black.
    for (int x = 0; x < cols; ++x) {
      uint8_t flag = kHdrOk;
      for (int c = 0; c < C; ++c) {
        const int i = x * C + c;
        if (den[i] > 0) continue;
        bool any_sat = false;
        for (int j = 0; j < n; ++j) any_sat |= std::min(int(rows[j][i]), top) >= sat;
        dst[x * C + (C == 3 ? 2 - c : 0)] = any_sat ? clamp[c] : 0.f;
        flag |= any_sat ? kHdrSaturated : kHdrBlack;
      }
      flags[x] = flag;
      *saturated += (flag & kHdrSaturated) != 0;
      *black += (flag & kHdrBlack) != 0;
    }
  }
}

}  // namespace

HdrResult MergeHdr(const Bracket& bracket, const ResponseCurve& response) {
  CheckBracket(bracket, "bracket");
  const cv::Mat& ref = bracket.images[0];
  const int channels = ref.channels();
  if (response.channels() != channels)
    throw InputError(
        "response", "channels",
        fmt::format("expected a curve with {} channels, got {}", channels, response.channels()));
  const int sat = response.saturation_level;
  const int black = response.black_level;
  const int levels = response.levels;
  if (sat >= levels || black + 2 > sat || int(response.log_inverse[0].size()) != levels)
    throw InputError("response", "levels",
                     "expected black < saturation < levels and one value per level");
  const std::vector<double> w = HatWeights(levels, black, sat);
  const int n = int(bracket.images.size());
  std::vector<double> log_dt(n);
  for (int j = 0; j < n; ++j) log_dt[j] = std::log(bracket.exposure_s[j]);
  std::vector<std::vector<Term>> terms(n, std::vector<Term>(size_t(levels) * channels));
  for (int j = 0; j < n; ++j)
    for (int z = 0; z < levels; ++z)
      for (int c = 0; c < channels; ++c)
        terms[j][size_t(z) * channels + c] = {
            float(w[z] * (response.log_inverse[c][z] - log_dt[j])), float(w[z])};
  // Saturated in every exposure: the largest radiance the bracket measures, g(sat - 1) at the
  // shortest exposure.
  const int shortest = int(std::min_element(bracket.exposure_s.begin(), bracket.exposure_s.end()) -
                           bracket.exposure_s.begin());
  std::vector<float> clamp(channels);
  for (int c = 0; c < channels; ++c)
    clamp[c] = float(std::exp(response.log_inverse[c][sat - 1] - log_dt[shortest]));

  HdrResult out;
  out.radiance = Image(ref.cols, ref.rows, channels);
  out.flags = cv::Mat(ref.rows, ref.cols, CV_8UC1, cv::Scalar(0));
  std::vector<int64_t> sat_count(NumChunks(ref.rows), 0), black_count(NumChunks(ref.rows), 0);
  ParallelForChunks(ref.rows, [&](int64_t y0, int64_t y1, int t) {
    const bool bytes = ref.depth() == CV_8U;
    auto rows = channels == 3 ? (bytes ? MergeRows<uint8_t, 3> : MergeRows<uint16_t, 3>)
                              : (bytes ? MergeRows<uint8_t, 1> : MergeRows<uint16_t, 1>);
    rows(bracket, terms, levels, sat, clamp, int(y0), int(y1), &out, &sat_count[t],
         &black_count[t]);
  });
  out.saturated_pixels = std::accumulate(sat_count.begin(), sat_count.end(), int64_t(0));
  out.black_pixels = std::accumulate(black_count.begin(), black_count.end(), int64_t(0));
  return out;
}

std::string ResponseToJson(const ResponseCurve& curve) {
  nlohmann::json j = {{"format", "srfkit-response"},
                      {"format_version", 1},
                      {"levels", curve.levels},
                      {"black_level", curve.black_level},
                      {"saturation_level", curve.saturation_level},
                      {"log_inverse", curve.log_inverse}};
  return j.dump() + "\n";
}

ResponseCurve ResponseFromJson(const std::string& text, const std::string& file) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {  // also out_of_range: a number overflow
    throw InputError(file, "", fmt::format("malformed JSON: {}", e.what()));
  }
  auto int_field = [&](const char* key, int lo, int hi) {
    if (!j.is_object() || !j.contains(key) || !j[key].is_number_integer())
      throw InputError(file, key, "expected an integer");
    const int64_t v = j[key].get<int64_t>();
    if (v < lo || v > hi)
      throw InputError(file, key, fmt::format("expected {}..{}, got {}", lo, hi, v));
    return int(v);
  };
  if (!j.is_object() || !j.contains("format") || j["format"] != "srfkit-response")
    throw InputError(file, "format", "expected \"srfkit-response\"");
  if (int_field("format_version", 1, 1) != 1)
    throw InputError(file, "format_version", "expected 1");
  ResponseCurve c;
  c.levels = int_field("levels", 4, 65536);
  c.black_level = int_field("black_level", 0, c.levels - 3);
  c.saturation_level = int_field("saturation_level", c.black_level + 2, c.levels - 1);
  const auto& g = j["log_inverse"];
  if (!g.is_array() || (g.size() != 1 && g.size() != 3))
    throw InputError(file, "log_inverse", "expected 1 or 3 curves");
  for (size_t ch = 0; ch < g.size(); ++ch) {
    if (!g[ch].is_array() || g[ch].size() != size_t(c.levels))
      throw InputError(file, fmt::format("log_inverse[{}]", ch),
                       fmt::format("expected {} numbers", c.levels));
    std::vector<double> v;
    v.reserve(c.levels);
    for (const auto& x : g[ch]) {
      if (!x.is_number() || !std::isfinite(x.get<double>()))
        throw InputError(file, fmt::format("log_inverse[{}]", ch), "expected finite numbers");
      v.push_back(x.get<double>());
    }
    c.log_inverse.push_back(std::move(v));
  }
  return c;
}

}  // namespace srf::acquire
