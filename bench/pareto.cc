#include "bench/pareto.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

namespace srf::bench {

double TradeOffPoint::Combined() const {
  return std::isnan(temporal_error) ? error : std::hypot(error, temporal_error);
}

namespace {

bool Finite(const TradeOffPoint& q) {
  return std::isfinite(q.seconds) && std::isfinite(q.error) &&
         (std::isnan(q.temporal_error) || std::isfinite(q.temporal_error));
}

// a dominates b: no worse in every measure compared, better in one.
bool Dominates(const TradeOffPoint& a, const TradeOffPoint& b, bool with_time, double tol) {
  const bool temporal = !std::isnan(a.temporal_error) && !std::isnan(b.temporal_error);
  // Identical errors in every measure (with two measures: the same images, e.g. two cut-offs that
  // cover the same pixels): one outcome, which time noise must not split.
  if (temporal && a.error == b.error && a.temporal_error == b.temporal_error) return false;
  if (with_time && a.seconds > (1 + tol) * b.seconds) return false;
  if (a.error > b.error || (temporal && a.temporal_error > b.temporal_error)) return false;
  return (with_time && (1 + tol) * a.seconds < b.seconds) || a.error < b.error ||
         (temporal && a.temporal_error < b.temporal_error);
}

std::vector<int> Undominated(const std::vector<TradeOffPoint>& p, bool with_time, double tol) {
  std::vector<int> out;
  for (int i = 0; i < int(p.size()); ++i) {
    if (!Finite(p[i])) continue;
    bool dominated = false;
    for (int j = 0; j < int(p.size()) && !dominated; ++j)
      dominated = j != i && Finite(p[j]) && Dominates(p[j], p[i], with_time, tol);
    if (!dominated) out.push_back(i);
  }
  std::sort(out.begin(), out.end(), [&](int a, int b) {
    return p[a].seconds != p[b].seconds ? p[a].seconds < p[b].seconds : p[a].error < p[b].error;
  });
  // Equal in every measure: keep one.
  out.erase(
      std::unique(out.begin(), out.end(),
                  [&](int a, int b) {
                    return p[a].seconds == p[b].seconds && p[a].error == p[b].error &&
                           (p[a].temporal_error == p[b].temporal_error ||
                            (std::isnan(p[a].temporal_error) && std::isnan(p[b].temporal_error)));
                  }),
      out.end());
  return out;
}

}  // namespace

std::vector<int> ParetoFront(const std::vector<TradeOffPoint>& p, double time_tolerance) {
  return Undominated(p, true, std::max(0.0, time_tolerance));
}

std::vector<int> ErrorFront(const std::vector<TradeOffPoint>& p) {
  return Undominated(p, false, 0);
}

std::vector<int> ChoosePresets(const std::vector<TradeOffPoint>& p, const std::vector<int>& front) {
  if (front.size() <= 2) return front;
  const int fast = front.front();
  int best = front.back();
  for (int i : front)
    if (p[i].Combined() < p[best].Combined()) best = i;
  if (best == fast) return {fast};
  auto lx = [&](int i) { return std::log(std::max(1e-300, p[i].seconds)); };
  auto ly = [&](int i) { return std::log(std::max(1e-300, p[i].Combined())); };
  // Normalise both axes to the extent between the two so the knee does not depend on units.
  const double sx = std::max(1e-12, lx(best) - lx(fast)), sy = std::max(1e-12, ly(fast) - ly(best));
  int knee = -1;
  double far = -INFINITY;
  for (int i : front) {
    if (i == fast || i == best || p[i].seconds > p[best].seconds) continue;
    const double x = (lx(i) - lx(fast)) / sx, y = (ly(fast) - ly(i)) / sy;
    const double d = (y - x) / std::sqrt(2.0);  // above the chord from (0,0) to (1,1)
    if (d > far) {
      far = d;
      knee = i;
    }
  }
  if (knee < 0) return {fast, best};
  return {fast, knee, best};
}

cv::Mat PlotTradeOff(const std::vector<TradeOffPoint>& points, const std::vector<int>& front,
                     const std::string& title, const std::string& error_name, bool temporal) {
  std::vector<TradeOffPoint> p = points;
  if (temporal)
    for (TradeOffPoint& q : p) q.error = q.temporal_error;
  bool two_d = true;
  for (const TradeOffPoint& q : points) two_d = two_d && std::isnan(q.temporal_error);
  const int w = 720, h = 480, left = 70, right = 20, top = 36, bottom = 50;
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (const TradeOffPoint& q : p)
    if (q.seconds > 0 && q.error > 0 && std::isfinite(q.seconds) && std::isfinite(q.error)) {
      x0 = std::min(x0, std::log10(q.seconds));
      x1 = std::max(x1, std::log10(q.seconds));
      y0 = std::min(y0, std::log10(q.error));
      y1 = std::max(y1, std::log10(q.error));
    }
  if (!(x1 >= x0)) x0 = 0, x1 = 1;
  if (!(y1 >= y0)) y0 = 0, y1 = 1;
  const double mx = std::max(0.05, 0.08 * (x1 - x0)), my = std::max(0.05, 0.08 * (y1 - y0));
  x0 -= mx, x1 += mx, y0 -= my, y1 += my;
  auto at = [&](const TradeOffPoint& q) {
    return cv::Point(int(left + (std::log10(q.seconds) - x0) / (x1 - x0) * (w - left - right)),
                     int(h - bottom - (std::log10(q.error) - y0) / (y1 - y0) * (h - top - bottom)));
  };
  const cv::Scalar black(0, 0, 0), grey(160, 160, 160), blue(200, 90, 20), red(30, 30, 200);
  cv::rectangle(img, cv::Point(left, top), cv::Point(w - right, h - bottom), black);
  for (int d = int(std::ceil(x0)); d <= int(std::floor(x1)); ++d) {
    const int x = int(left + (d - x0) / (x1 - x0) * (w - left - right));
    cv::line(img, cv::Point(x, h - bottom), cv::Point(x, h - bottom + 5), black);
    cv::putText(img, fmt::format("1e{}", d), cv::Point(x - 12, h - bottom + 18),
                cv::FONT_HERSHEY_SIMPLEX, 0.4, black, 1, cv::LINE_AA);
  }
  for (int d = int(std::ceil(y0)); d <= int(std::floor(y1)); ++d) {
    const int y = int(h - bottom - (d - y0) / (y1 - y0) * (h - top - bottom));
    cv::line(img, cv::Point(left - 5, y), cv::Point(left, y), black);
    cv::putText(img, fmt::format("1e{}", d), cv::Point(left - 40, y + 4), cv::FONT_HERSHEY_SIMPLEX,
                0.4, black, 1, cv::LINE_AA);
  }
  cv::putText(img, "run time (s, log)", cv::Point(w / 2 - 60, h - 12), cv::FONT_HERSHEY_SIMPLEX,
              0.45, black, 1, cv::LINE_AA);
  cv::putText(img, error_name + " (log)", cv::Point(6, top - 10), cv::FONT_HERSHEY_SIMPLEX, 0.45,
              black, 1, cv::LINE_AA);
  cv::putText(img, title, cv::Point(left + 180, top - 12), cv::FONT_HERSHEY_SIMPLEX, 0.5, black, 1,
              cv::LINE_AA);
  for (const TradeOffPoint& q : p)
    if (q.seconds > 0 && q.error > 0) cv::circle(img, at(q), 3, grey, cv::FILLED, cv::LINE_AA);
  if (two_d)
    for (size_t k = 0; k + 1 < front.size(); ++k)
      cv::line(img, at(p[front[k]]), at(p[front[k + 1]]), blue, 2, cv::LINE_AA);
  for (int i : front) cv::circle(img, at(p[i]), 4, blue, cv::FILLED, cv::LINE_AA);
  for (const TradeOffPoint& q : p)
    if (!q.preset.empty() && q.seconds > 0 && q.error > 0) {
      cv::circle(img, at(q), 8, red, 2, cv::LINE_AA);
      cv::putText(img, q.preset, at(q) + cv::Point(10, -8), cv::FONT_HERSHEY_SIMPLEX, 0.5, red, 1,
                  cv::LINE_AA);
    }
  return img;
}

}  // namespace srf::bench
