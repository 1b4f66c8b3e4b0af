#include "bench/harness.h"

#include <sys/utsname.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <thread>

#include <fmt/format.h>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/options.h"
#include "core/version.h"

namespace srf::bench {

std::string BenchOptions::Check() const {
  if (repeats < 1 || repeats > 1000) return "repeats: expected 1..1000";
  return {};
}

void SuiteReport::AddFigure(const std::string& name, double value, const std::string& unit) {
  figures_.push_back({name, unit, value});
}

void SuiteReport::AddTarget(const std::string& name, double value, const std::string& unit,
                            const std::string& op, double target, const std::string& source) {
  const bool met = op == "<=" ? value <= target : value >= target;
  targets_.push_back({name, unit, op, value, target, met, source});
}

double MedianSeconds(int repeats, const std::function<void()>& fn) {
  fn();
  std::vector<double> t;
  for (int i = 0; i < repeats; ++i) {
    const auto a = std::chrono::steady_clock::now();
    fn();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count());
  }
  std::nth_element(t.begin(), t.begin() + t.size() / 2, t.end());
  return t[t.size() / 2];
}

namespace {

nlohmann::json Machine() {
  utsname u{};
  uname(&u);
  char host[256] = {0};
  gethostname(host, sizeof host - 1);
  return {{"host", host},
          {"kernel", fmt::format("{} {}", u.sysname, u.release)},
          {"arch", u.machine},
          {"hardware_threads", std::thread::hardware_concurrency()}};
}

std::string Summary(const nlohmann::json& r) {
  std::string s = fmt::format(
      "# srf bench\n\nsrfkit {} on {} ({} hardware threads)\n", r["commit"].get<std::string>(),
      r["machine"]["host"].get<std::string>(), r["machine"]["hardware_threads"].get<int>());
  for (const auto& [name, suite] : r["suites"].items()) {
    s += fmt::format("\n## {}\n\n| figure | value | unit |\n|---|---|---|\n", name);
    for (const auto& f : suite["figures"])
      s += fmt::format("| {} | {:.6g} | {} |\n", f["name"].get<std::string>(),
                       f["value"].get<double>(), f["unit"].get<std::string>());
    if (!suite["targets"].empty()) {
      s += "\n| target | value | bound | met | source |\n|---|---|---|---|---|\n";
      for (const auto& t : suite["targets"])
        s += fmt::format("| {} | {:.6g} {} | {} {:.6g} | {} | {} |\n", t["name"].get<std::string>(),
                         t["value"].get<double>(), t["unit"].get<std::string>(),
                         t["op"].get<std::string>(), t["target"].get<double>(),
                         t["met"].get<bool>() ? "yes" : "**no**", t["source"].get<std::string>());
    }
  }
  return s;
}

}  // namespace

nlohmann::json RunBench(const std::string& suite, const std::string& out_dir,
                        const BenchOptions& options) {
  BenchOptions o = options;
  o.out_dir = out_dir;
  const auto& suites = Suites();
  if (suite != "all" && !suites.count(suite)) {
    std::string names;
    for (const auto& [n, f] : suites) names += (names.empty() ? "" : ", ") + n;
    throw InputError("--suite", "",
                     fmt::format("expected all or one of {}, got \"{}\"", names, suite));
  }
  nlohmann::json r = {{"format", "srfkit-bench"},
                      {"format_version", 1},
                      {"commit", fmt::format("{} ({})", kVersion, kGitRevision)},
                      {"machine", Machine()},
                      {"options", OptionsToJson(o)},
                      {"suites", nlohmann::json::object()}};
  for (const auto& [name, fn] : suites) {
    if (suite != "all" && suite != name) continue;
    spdlog::info("bench: suite {}", name);
    SuiteReport rep;
    const auto start = std::chrono::steady_clock::now();
    fn(o, &rep);
    nlohmann::json js = {{"figures", nlohmann::json::array()},
                         {"targets", nlohmann::json::array()}};
    for (const auto& f : rep.figures())
      js["figures"].push_back({{"name", f.name}, {"value", f.value}, {"unit", f.unit}});
    for (const auto& t : rep.targets())
      js["targets"].push_back({{"name", t.name},
                               {"value", t.value},
                               {"unit", t.unit},
                               {"op", t.op},
                               {"target", t.target},
                               {"met", t.met},
                               {"source", t.source}});
    js["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    r["suites"][name] = js;
  }
  WriteFileAtomic(fs::path(out_dir) / "results.json", r.dump(2) + "\n");
  WriteFileAtomic(fs::path(out_dir) / "summary.md", Summary(r));
  return r;
}

}  // namespace srf::bench
