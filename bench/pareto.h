#pragma once
// Run time against error (issue 9 item 3): the Pareto front of measured settings and its plot.
// A setting is on the front when no other setting is both at least as fast and at least as
// accurate, and strictly better in one of the two.

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace srf::bench {

struct TradeOffPoint {
  std::string label;   // the setting, e.g. "k=4 lamps=3 cutoff=2"
  double seconds = 0;  // run time (lower is better)
  double error = 0;    // error measure (lower is better), e.g. 1/PSNR or RMS
  std::string preset;  // "" or the preset name this setting is (fast, balanced, best)
};

// Indices of the points on the front, sorted by increasing time (so by decreasing error).
// Points with a non-finite time or error are never on it.
std::vector<int> ParetoFront(const std::vector<TradeOffPoint>& points);

// The three presets from a front: the fastest, the most accurate, and between them the point
// nearest the front's knee (largest distance from the chord joining the two ends, on log axes).
// Returns front indices {fast, balanced, best}; fewer when the front has fewer points.
std::vector<int> ChoosePresets(const std::vector<TradeOffPoint>& points,
                               const std::vector<int>& front);

// Error against time on log-log axes: every point grey, the front joined in blue, presets marked
// and named. `error_name` labels the vertical axis.
cv::Mat PlotTradeOff(const std::vector<TradeOffPoint>& points, const std::vector<int>& front,
                     const std::string& title, const std::string& error_name);

}  // namespace srf::bench
