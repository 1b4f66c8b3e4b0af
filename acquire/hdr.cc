#include "acquire/hdr.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include <fmt/format.h>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <nlohmann/json.hpp>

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
    std::vector<Eigen::Triplet<double>> t;
    std::vector<double> rhs;
    int row = 0;
    for (int i = 0; i < P; ++i) {
      const auto& br = brackets[candidates[i].bracket];
      for (size_t j = 0; j < br.images.size(); ++j) {
        const int z = std::min(Sample(br.images[j], candidates[i].y, candidates[i].x, c), sat);
        if (w[z] <= 0) continue;
        t.emplace_back(row, z, w[z]);
        t.emplace_back(row, levels + i, -w[z]);
        rhs.push_back(w[z] * std::log(br.exposure_s[j]));
        ++row;
      }
    }
    t.emplace_back(row, mid, 1.0);
    rhs.push_back(0.0);
    ++row;
    // Smoothness over every level; a small floor on the weight keeps levels outside the data
    // determined (they extrapolate smoothly instead of making the system singular).
    for (int z = 1; z + 1 < levels; ++z) {
      const double s = smooth_scale * std::max(w[z], 0.02);
      t.emplace_back(row, z - 1, s);
      t.emplace_back(row, z, -2 * s);
      t.emplace_back(row, z + 1, s);
      rhs.push_back(0.0);
      ++row;
    }
    Eigen::SparseMatrix<double> A(row, levels + P);
    A.setFromTriplets(t.begin(), t.end());
    Eigen::VectorXd bvec = Eigen::Map<Eigen::VectorXd>(rhs.data(), Eigen::Index(rhs.size()));
    Eigen::SparseMatrix<double> AtA = A.transpose() * A;
    // A sample black or saturated in every exposure of this channel has no equation; the tiny
    // ridge keeps its ln E determined (at 0) instead of making the system singular.
    for (int i = 0; i < P; ++i) AtA.coeffRef(levels + i, levels + i) += 1e-12;
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(AtA);
    if (solver.info() != Eigen::Success)
      throw RuntimeError("response recovery: the least-squares system is singular");
    const Eigen::VectorXd x = solver.solve(A.transpose() * bvec);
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

// The merge of rows [y0, y1) for sample type T. Per channel and level the tables hold w(z) and
// w(z) g(z), so a sample costs two loads and a multiply-add: ln E = (sum w g - sum w ln dt) /
// sum w.
template <typename T>
void MergeRows(const Bracket& bracket, const ResponseCurve& response,
               const std::vector<std::vector<float>>& wt, const std::vector<std::vector<float>>& wg,
               const std::vector<double>& log_dt, int shortest, int y0, int y1, HdrResult* out,
               int64_t* saturated, int64_t* black) {
  const int n = int(bracket.images.size());
  const int channels = bracket.images[0].channels();
  const int cols = bracket.images[0].cols;
  const int sat = response.saturation_level, top = response.levels - 1;
  std::vector<const T*> rows(n);
  for (int y = y0; y < y1; ++y) {
    for (int j = 0; j < n; ++j) rows[j] = bracket.images[j].ptr<T>(y);
    uint8_t* flags = out->flags.ptr<uint8_t>(y);
    float* dst = &out->radiance.data[size_t(y) * cols * channels];
    for (int x = 0; x < cols; ++x) {
      uint8_t flag = kHdrOk;
      for (int c = 0; c < channels; ++c) {
        const float* w = wt[c].data();
        const float* g = wg[c].data();
        double num = 0, den = 0;
        bool any_sat = false;
        const int k = x * channels + c;
        for (int j = 0; j < n; ++j) {
          const int z = std::min(int(rows[j][k]), top);
          num += double(g[z]) - double(w[z]) * log_dt[j];
          den += w[z];
          any_sat |= z >= sat;
        }
        double e;
        if (den > 0) {
          e = std::exp(num / den);
        } else if (any_sat) {
          e = std::exp(response.log_inverse[c][sat - 1] - log_dt[shortest]);
          flag |= kHdrSaturated;
        } else {
          e = 0.0;
          flag |= kHdrBlack;
        }
        // Output RGB from OpenCV's BGR.
        dst[x * channels + (channels == 3 ? 2 - c : 0)] = float(e);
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
  if (sat >= response.levels || black + 2 > sat ||
      int(response.log_inverse[0].size()) != response.levels)
    throw InputError("response", "levels",
                     "expected black < saturation < levels and one value per level");
  const std::vector<double> w = HatWeights(response.levels, black, sat);
  std::vector<std::vector<float>> wt(channels, std::vector<float>(response.levels)), wg = wt;
  for (int c = 0; c < channels; ++c)
    for (int z = 0; z < response.levels; ++z) {
      wt[c][z] = float(w[z]);
      wg[c][z] = float(w[z] * response.log_inverse[c][z]);
    }
  const int n = int(bracket.images.size());
  std::vector<double> log_dt(n);
  for (int j = 0; j < n; ++j) log_dt[j] = std::log(bracket.exposure_s[j]);
  const int shortest = int(std::min_element(bracket.exposure_s.begin(), bracket.exposure_s.end()) -
                           bracket.exposure_s.begin());

  HdrResult out;
  out.radiance = Image(ref.cols, ref.rows, channels);
  out.flags = cv::Mat(ref.rows, ref.cols, CV_8UC1, cv::Scalar(0));
  std::vector<int64_t> sat_count(NumChunks(ref.rows), 0), black_count(NumChunks(ref.rows), 0);
  ParallelForChunks(ref.rows, [&](int64_t y0, int64_t y1, int t) {
    if (ref.depth() == CV_8U)
      MergeRows<uint8_t>(bracket, response, wt, wg, log_dt, shortest, int(y0), int(y1), &out,
                         &sat_count[t], &black_count[t]);
    else
      MergeRows<uint16_t>(bracket, response, wt, wg, log_dt, shortest, int(y0), int(y1), &out,
                          &sat_count[t], &black_count[t]);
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
