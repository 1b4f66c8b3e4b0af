// srf calibrate SCAN [--force] [options]   the scan's rig from its target and sphere captures
// srf calibrate SCAN --method colmap        COLMAP's structure from motion on the object images
// srf calibrate intrinsics --images DIR --pattern chessboard:9x6:0.025 --out camera.json

#include <fmt/format.h>

#include "calibrate/colmap_sfm.h"
#include "calibrate/intrinsics.h"
#include "calibrate/scan_calibration.h"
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
  RequireParentFolder(a.out, "--out");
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

struct ScanArgs {
  std::string scan;
  std::string method = NameOf(calibrate::CalibrationMethod::kTarget);
  bool force = false;
  calibrate::ScanCalibrationOptions defaults;
  OptionFlags flags;
  calibrate::ColmapSfmOptions colmap_defaults;
  OptionFlags colmap_flags;
};

int RunColmap(const ScanArgs& a) {
  calibrate::ColmapSfmOptions options = a.colmap_defaults;
  ApplyOptionFlags(a.colmap_flags, &options);
  CheckOptions(options, "<command line>");
  const auto r = calibrate::ColmapCalibrateScan(a.scan, options, ForceIf(a.force));
  if (r.skipped) {
    fmt::print("calibrate --method colmap: up to date (use --force to rerun)\n");
    return 0;
  }
  fmt::print("COLMAP against {}, {} views\n", r.reference, r.views);
  if (options.triangulate)
    fmt::print(
        "  point_triangulator with its poses: {} points, {} observations, reprojection "
        "{:.3f} px (COLMAP), {:.3f} px (ours)\n",
        r.triangulated_points, r.triangulated_observations, r.triangulated_error_px,
        r.triangulated_own_error_px);
  if (options.mapper)
    fmt::print(
        "  mapper: {} of {} views registered ({} models), {} points, reprojection {:.3f} px\n"
        "  aligned (scale {:.4f}): {} views agree (median centre {:.2f} mm); over them centres "
        "RMS {:.2f} mm, max {:.2f} mm, rotation mean {:.3f} deg, max {:.3f} deg\n",
        r.registered, r.views, r.models, r.mapper_points, r.mapper_error_px,
        r.acq_from_colmap.scale, r.inliers, r.centre_median_mm, r.centre_rms_mm, r.centre_max_mm,
        r.rotation_mean_deg, r.rotation_max_deg);
  fmt::print("  {}\n", r.rig_note);
  fmt::print("wrote {}/calib/colmap_report.json and calib/colmap_sfm/\n", a.scan);
  return 0;
}

int RunScan(const ScanArgs& a) {
  if (a.scan.empty())
    throw InputError("<command line>", "SCAN", "a scan folder, or the intrinsics subcommand");
  const auto method =
      EnumFromName<calibrate::CalibrationMethod>(a.method, "<command line>", "--method");
  const bool colmap = method == calibrate::CalibrationMethod::kColmap;
  // Each method's options belong to it: one given with the other method is an error.
  const OptionFlags& other = colmap ? a.flags : a.colmap_flags;
  if (!other.given.empty())
    throw InputError("<command line>", FlagName(other.given.begin()->first),
                     fmt::format("an option of the other method than --method {}", a.method));
  if (colmap) return RunColmap(a);
  calibrate::ScanCalibrationOptions options = a.defaults;
  ApplyOptionFlags(a.flags, &options);
  CheckOptions(options, "<command line>");
  const auto r = calibrate::CalibrateScan(a.scan, options, ForceIf(a.force));
  if (r.skipped) {
    fmt::print("calibrate: up to date (use --force to rerun)\n");
    return 0;
  }
  fmt::print("target found in {} of {} images; rig BA RMS {:.3f} px over {} corners\n", r.detected,
             r.images, r.ba.rms_px, r.ba.observations);
  for (size_t c = 0; c < r.rig.cameras.size(); ++c)
    fmt::print("  {}: RMS {:.3f} px, fx {:.2f}, position sigma {:.3f} mm\n", r.rig.cameras[c].id,
               r.ba.camera_rms_px[c], r.ba.intrinsics[c].fx(), 1e3 * r.ba.position_sigma_m[c]);
  if (r.lamps_calibrated)
    fmt::print("lamps ({}): {} directions, ray spread {:.3f} deg, sphere rim RMS {:.3f} px{}\n",
               NameOf(r.lamps.fit.lamp_model), r.lamps.fit.lamp.size(), r.lamps.fit.spread_deg,
               r.lamps.rim_rms_px,
               r.lamps.fit.arm_model_used ? ", arm model" : "; " + r.lamps.fit.arm_note);
  else
    fmt::print("lamps: the rig file's (no mirror sphere captures)\n");
  fmt::print("{} images rejected (calib/report.json says why)\n", r.rejected.size());
  fmt::print("wrote {}/calib\n", a.scan);
  return 0;
}

}  // namespace

std::vector<Registered> RegisterCalibrate(CLI::App* parent) {
  CLI::App* cal = parent->add_subcommand(
      "calibrate", "Calibrate a scan's rig (srf calibrate SCAN) or one camera (intrinsics)");
  cal->require_subcommand(0, 1);
  auto scan_args = std::make_shared<ScanArgs>();
  cal->add_option("scan", scan_args->scan,
                  "scan folder: targets/ in, calib/ out (rig.json, report.json, residuals.png, "
                  "ceres.txt, colmap/)");
  cal->add_flag("--force", scan_args->force, "rerun even when calib/ is up to date");
  cal->add_option("--method", scan_args->method,
                  NameHelp<calibrate::CalibrationMethod>() +
                      ". COLMAP runs on hdr/ (all lamps summed) with point_triangulator on "
                      "the reference poses, aligned to calib/rig.json, or to rig.yaml's nominal "
                      "rig when there is none and then written as calib/rig.json when every view "
                      "registers and agrees (--colmap-max-median-mm); it writes "
                      "calib/colmap_report.json and calib/colmap_sfm/")
      ->capture_default_str();
  AddOptionFlags(cal, scan_args->defaults, &scan_args->flags);
  AddOptionFlags(cal, scan_args->colmap_defaults, &scan_args->colmap_flags);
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
  return {{cal, [scan_args] { return RunScan(*scan_args); }},
          {intr, [args] { return RunIntrinsics(*args); }}};
}

}  // namespace srf::cli
