#pragma once
// Run time against error: the Pareto front of measured settings and its plot.
// A setting is on the front when no other setting is at least as fast and at least as accurate
// in every error measured, and strictly better in one of them. Two errors may be measured: the
// error of each frame and the temporal error (of the change from one frame to the next, which
// popping between blended views or lamps shows in), so the front lies in (time, error, temporal
// error) when both points have the second.
//
// Errors are deterministic, times are not (a shared machine's noise is several per cent). A
// setting on the front of the errors alone (ErrorFront: no other setting is as accurate in both)
// stays on the whole front whatever the times measure. Settings equal in both errors (the same
// images) are one outcome: neither dominates the other, whatever their times.

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace srf::bench {

struct TradeOffPoint {
  std::string label;            // the setting, e.g. "k=4 lamps=3 cutoff=2"
  double seconds = 0;           // run time (lower is better)
  double error = 0;             // error measure (lower is better), e.g. 1/PSNR or RMS
  std::string preset;           // "" or the preset name this setting is (fast, balanced, best)
  double temporal_error = NAN;  // a second error (lower is better); NaN: not measured
  // The two errors as one: hypot(error, temporal_error), or error alone.
  double Combined() const;
};

// Indices of the points on the front, sorted by increasing time. Points with a non-finite time or
// error are never on it. `time_tolerance` τ is the run-to-run noise of the times, relative: a is
// at least as fast as b when t_a ≤ (1 + τ) t_b and faster when (1 + τ) t_a < t_b, so times
// closer than the noise do not decide (τ = 0: exact comparison; then a two-dimensional front is
// sorted by decreasing error too).
std::vector<int> ParetoFront(const std::vector<TradeOffPoint>& points, double time_tolerance = 0);

// Indices of the points no other point matches in every error and beats in one (time ignored),
// sorted by increasing time. Each is on ParetoFront too.
std::vector<int> ErrorFront(const std::vector<TradeOffPoint>& points);

// The three presets from a front (sorted by time): the fastest, the most accurate (least
// Combined() error), and between them the point nearest the knee (largest distance above the
// chord joining the two, on log axes of time and Combined() error). Returns point indices
// {fast, balanced, best}; fewer when the front has fewer points.
std::vector<int> ChoosePresets(const std::vector<TradeOffPoint>& points,
                               const std::vector<int>& front);

// Error against time on log-log axes: every point grey, the front's points in blue (joined when
// the front is two-dimensional), presets marked and named. `error_name` labels the vertical axis;
// `temporal` plots temporal_error instead of error.
cv::Mat PlotTradeOff(const std::vector<TradeOffPoint>& points, const std::vector<int>& front,
                     const std::string& title, const std::string& error_name,
                     bool temporal = false);

}  // namespace srf::bench
