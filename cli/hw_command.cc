// srf hw list: what each device back end can find.
// srf hw check RIG (or --rig RIG): open every device of a rig, exercise it, print a pass/fail
// table.

#include <algorithm>

#include <fmt/format.h>

#include "cli/command.h"
#include "cli/usage.h"
#include "core/rig.h"
#include "hw/clock.h"
#include "hw/devices.h"
#include "hw/hw_check.h"
#include "hw/lamp_bank.h"
#include "hw/safe_stop.h"
#include "pipeline/devices.h"
#include "sim/devices/register.h"
#include "sim/register_cameras.h"
#include "sim/sim_world.h"

namespace srf::cli {
namespace {

int HwList() {
  for (const auto& b : hw::ListBackends()) {
    fmt::print("{}:\n", b.backend);
    if (!b.problem.empty())
      fmt::print("  cannot search: {}\n", b.problem);
    else if (b.devices.empty())
      fmt::print("  none found (looked for {})\n", b.looked_for);
    for (const auto& d : b.devices) fmt::print("  {}\n", d);
  }
  return 0;
}

int HwCheck(const std::string& path, double move_deg) {
  const Rig rig = LoadRig(path);
  hw::InstallSafeStopSignalHandlers();  // Ctrl-C during a blink leaves the lamps off
  hw::DeviceRegistry registry = hw::RealBackends();
  if (pipeline::UsesSimulatedDevices(rig)) {
    auto state = std::make_shared<sim::WorldState>(rig.lamps.size());
    sim::RegisterSimDevices(&registry, rig, state, hw::SystemClock());
    // Simulated cameras need the rig's sim section (its scene); a rig that simulates only some
    // devices has none, and its "sim" cameras then report that no back end is registered.
    if (rig.sim.IsDefined() && !rig.sim.IsNull())
      sim::RegisterSimCameras(&registry,
                              std::shared_ptr<sim::SimWorld>(sim::SimWorld::FromRig(rig)), state,
                              hw::SystemClock());
  }
  hw::CheckOptions options;
  options.move_deg = move_deg;
  const auto rows = hw::CheckRig(rig, registry, options, hw::SystemClock());
  size_t w_dev = 6, w_check = 5;
  for (const auto& r : rows) {
    w_dev = std::max(w_dev, r.device.size());
    w_check = std::max(w_check, r.check.size());
  }
  fmt::print("hw check of rig {} ({})\n", rig.name, path);
  fmt::print("  {:<{}}  {:<{}}  {:<4}  {}\n", "device", w_dev, "check", w_check, "", "detail");
  int failed = 0;
  for (const auto& r : rows) {
    fmt::print("  {:<{}}  {:<{}}  {:<4}  {}\n", r.device, w_dev, r.check, w_check,
               r.pass ? "pass" : "FAIL", r.detail);
    failed += !r.pass;
  }
  fmt::print("{} checks: {} passed, {} failed\n", rows.size(), rows.size() - failed, failed);
  return failed ? 1 : 0;
}

}  // namespace

std::vector<Registered> RegisterHw(CLI::App* parent) {
  CLI::App* hw = parent->add_subcommand("hw", "Find and check the rig's devices");
  hw->require_subcommand(1);
  CLI::App* list = hw->add_subcommand("list", "Show the devices each back end can find");
  CLI::App* check = hw->add_subcommand(
      "check", "Open every device of a rig, move, blink and grab once, and print what passed");
  const auto path = AddRigArgument(check, /*required=*/true);
  auto move_deg = std::make_shared<double>(2.0);
  check->add_option("--move-deg", *move_deg, "how far each axis moves and back")
      ->check(NumberBetween(0.01, 90.0));
  return {{hw, nullptr}, {list, [] { return HwList(); }}, {check, [path, move_deg] {
                                                             return HwCheck(*path, *move_deg);
                                                           }}};
}

}  // namespace srf::cli
