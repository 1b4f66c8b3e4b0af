#pragma once
// A subcommand of `srf`: parse -> check -> one library call -> report (STYLE.md habit 4).
// Each command file defines one Register* function that adds its CLI11 subcommand and returns the
// function run when it is chosen. A subcommand exists here only once it works.

#include <functional>
#include <vector>

#include <CLI/CLI.hpp>

namespace srf::cli {

// Returns the action run after parsing when this subcommand (or one of its own) was chosen.
using Action = std::function<int()>;

struct Registered {
  CLI::App* app;
  Action action;
};

std::vector<Registered> RegisterRig(CLI::App* parent);
std::vector<Registered> RegisterScan(CLI::App* parent);
std::vector<Registered> RegisterImage(CLI::App* parent);
std::vector<Registered> RegisterCalibrate(CLI::App* parent);
std::vector<Registered> RegisterHw(CLI::App* parent);
std::vector<Registered> RegisterBench(CLI::App* parent);
std::vector<Registered> RegisterSim(CLI::App* parent);
std::vector<Registered> RegisterReport(CLI::App* parent);
std::vector<Registered> RegisterRender(CLI::App* parent);
std::vector<Registered> RegisterBuild(CLI::App* parent);
std::vector<Registered> RegisterVerify(CLI::App* parent);
std::vector<Registered> RegisterAcquire(CLI::App* parent);
std::vector<Registered> RegisterRun(CLI::App* parent);
std::vector<Registered> RegisterSlurm(CLI::App* parent);
std::vector<Registered> RegisterView(CLI::App* parent);

}  // namespace srf::cli
