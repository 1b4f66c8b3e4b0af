// srf rig show RIG (or --rig RIG): load and check a rig file, print what it describes.

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "cli/command.h"
#include "cli/usage.h"
#include "core/rig.h"

namespace srf::cli {
namespace {

int RigShow(const std::string& path) {
  const Rig rig = LoadRig(path);
  fmt::print("rig {} ({})\n", rig.name, path);
  fmt::print("  {} cameras x {} table steps = {} views\n", rig.cameras.size(), rig.turntable.steps,
             rig.NumViews());
  fmt::print("  {} lamps x {} arm positions = {} lamp directions per view\n", rig.lamps.size(),
             rig.NumArmPositions(), rig.NumLampDirections());
  fmt::print("  {:<8} {:<7} {:>9} {:>9} {:>9} {:<9} {}\n", "camera", "backend", "size", "fx", "fy",
             "format", "centre in rig (m)");
  for (const auto& c : rig.cameras) {
    const auto ctr = c.cam_from_rig.Center();
    fmt::print("  {:<8} {:<7} {:>4}x{:<4} {:>9.2f} {:>9.2f} {:<9} ({:.3f}, {:.3f}, {:.3f})\n", c.id,
               c.backend, c.intrinsics.width, c.intrinsics.height, c.intrinsics.fx(),
               c.intrinsics.fy(), c.pixel_format, ctr.x(), ctr.y(), ctr.z());
  }
  fmt::print("  turntable: {} backend, {:.1f} deg per step\n", rig.turntable.backend,
             360.0 / rig.turntable.steps);
  if (rig.lamp_arm)
    fmt::print("  lamp arm: {} backend, positions {} deg\n", rig.lamp_arm->backend,
               fmt::join(rig.lamp_arm->positions_deg, ", "));
  if (rig.target)
    fmt::print("  target: {} {}x{}, {:.4f} m squares\n", NameOf(rig.target->type), rig.target->cols,
               rig.target->rows, rig.target->square_m);
  if (rig.mirror_sphere)
    fmt::print("  mirror sphere: radius {:.4f} m\n", rig.mirror_sphere->radius_m);
  return 0;
}

}  // namespace

std::vector<Registered> RegisterRig(CLI::App* parent) {
  CLI::App* rig = parent->add_subcommand("rig", "Inspect rig description files (rig.yaml)");
  rig->require_subcommand(1);
  CLI::App* show =
      rig->add_subcommand("show", "Check a rig file and print its devices and geometry");
  const auto path = AddRigArgument(show, /*required=*/true);
  return {{rig, nullptr}, {show, [path] { return RigShow(*path); }}};
}

}  // namespace srf::cli
