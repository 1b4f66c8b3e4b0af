// srf calibrate intrinsics --images DIR --pattern chessboard:9x6:0.025 --out camera.json

#include <fmt/format.h>

#include "calibrate/intrinsics.h"
#include "cli/command.h"
#include "core/fs.h"
#include "core/options.h"

namespace srf::cli {
namespace {

struct IntrinsicsArgs {
  std::string images, pattern, out;
  calibrate::IntrinsicsOptions defaults;
  OptionFlags flags;
};

int RunIntrinsics(const IntrinsicsArgs& a) {
  const auto spec = calibrate::PatternSpec::Parse(a.pattern, "--pattern");
  calibrate::IntrinsicsOptions options = a.defaults;
  ApplyOptionFlags(a.flags, &options);
  CheckOptions(options, "<command line>");
  const auto r = calibrate::CalibrateIntrinsicsFromFolder(a.images, spec, options);
  WriteFileAtomic(a.out, calibrate::IntrinsicsToJson(r));
  const auto& p = r.camera.params;
  fmt::print("camera {}x{} from {} images ({} rejected)\n", r.camera.width, r.camera.height,
             r.used.size(), r.rejected.size());
  fmt::print("  fx {:.3f} ± {:.3f}  fy {:.3f} ± {:.3f}  cx {:.3f} ± {:.3f}  cy {:.3f} ± {:.3f}\n",
             p[0], r.stddev[0], p[1], r.stddev[1], p[2], r.stddev[2], p[3], r.stddev[3]);
  fmt::print("  k1 {:.5f}  k2 {:.5f}  p1 {:.5f}  p2 {:.5f}  k3 {:.5f}\n", p[4], p[5], p[6], p[7],
             p[8]);
  fmt::print("  reprojection RMS {:.4f} px (OpenCV's initial solution {:.4f} px)\n", r.rms_px,
             r.opencv_rms_px);
  for (const auto& [img, why] : r.rejected) fmt::print("  rejected {}: {}\n", img, why);
  fmt::print("wrote {}\n", a.out);
  return 0;
}

}  // namespace

std::vector<Registered> RegisterCalibrate(CLI::App* parent) {
  CLI::App* cal = parent->add_subcommand("calibrate", "Calibrate cameras and the rig");
  cal->require_subcommand(1);
  CLI::App* intr = cal->add_subcommand(
      "intrinsics", "Intrinsics of one camera from a folder of pattern images (OpenCV + Ceres)");
  auto args = std::make_shared<IntrinsicsArgs>();
  intr->add_option("--images", args->images, "folder of images of the pattern")->required();
  intr->add_option("--pattern", args->pattern,
                   "chessboard:COLSxROWS:SQUARE_M (inner corners) or "
                   "charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT]")
      ->required();
  intr->add_option("--out", args->out, "camera.json to write")->required();
  AddOptionFlags(intr, args->defaults, &args->flags);
  return {{cal, nullptr}, {intr, [args] { return RunIntrinsics(*args); }}};
}

}  // namespace srf::cli
