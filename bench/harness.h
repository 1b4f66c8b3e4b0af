#pragma once
// `srf bench`: whole-stage benchmarks that measure run time against error and write one results
// file (ARCHITECTURE.md section 12). A suite measures figures (a value with its unit) and checks
// targets (a figure against a bound, with `met`). Timings are medians of
// repeated runs; a comparison with a baseline (OpenCV, a brute-force method) is a ratio of
// medians measured side by side in the same process, never against a number from another run.
//
//   DIR/results.json   {"machine", "commit", "options", "suites": {name: {"figures": [...],
//                       "targets": [...]}}}; a figure {name, value, unit}, a target
//                       {name, value, unit, op, target, met, source}
//   DIR/summary.md     the same as tables

#include <functional>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace srf::bench {

struct BenchOptions {
  int repeats = 5;      // timed repetitions per measurement (the median is reported)
  bool doll = false;    // also run the doll-scale workloads
  std::string out_dir;  // where suites write pictures (plots); set by RunBench, not a flag
  template <typename V>
  void Visit(V&& v) {
    v("repeats", repeats, "timed repetitions per measurement (median reported)");
    v("doll", doll, "also run the doll-scale workloads");
  }
  std::string Check() const;
};

struct Figure {
  std::string name, unit;
  double value = 0;
};

struct Target {
  std::string name, unit, op;  // op: "<=" or ">="
  double value = 0, target = 0;
  bool met = false;
  std::string source;  // what sets the bound: the paper, a stage's target, a property
};

class SuiteReport {
 public:
  void AddFigure(const std::string& name, double value, const std::string& unit);
  // Records value against the bound; met when value op target.
  void AddTarget(const std::string& name, double value, const std::string& unit,
                 const std::string& op, double target, const std::string& source);
  const std::vector<Figure>& figures() const { return figures_; }
  const std::vector<Target>& targets() const { return targets_; }

 private:
  std::vector<Figure> figures_;
  std::vector<Target> targets_;
};

using SuiteFn = std::function<void(const BenchOptions&, SuiteReport*)>;

// The suites by name, in a fixed order.
const std::map<std::string, SuiteFn>& Suites();

// Median wall time in seconds of `repeats` runs of fn (after one untimed warm-up run).
double MedianSeconds(int repeats, const std::function<void()>& fn);

// Runs the named suite ("all" for every one) and writes DIR/results.json and DIR/summary.md
// atomically. Returns the results JSON.
nlohmann::json RunBench(const std::string& suite, const std::string& out_dir,
                        const BenchOptions& options);

}  // namespace srf::bench
