#include "sim/truth_scan.h"

#include <fmt/format.h>
#include <opencv2/core.hpp>

#include "core/error.h"
#include "core/image.h"
#include "core/log.h"
#include "core/progress.h"
#include "scan/layout.h"
#include "scan/scan_folder.h"

namespace srf::sim {

CalibratedRig TrueCalibration(const SimWorld& world) {
  // SimWorld renders from true_rig() (its CamFromAcq and LampInAcq use the same cameras, table
  // angles, arm angles and lamps), so the nominal values of the true rig are the truth.
  return CalibratedRig::FromRig(world.true_rig());
}

void WriteTruthScan(SimWorld& world, const std::string& rig_yaml, const fs::path& root,
                    const TruthScanOptions& options) {
  ScanFolder scan = ScanFolder::Create(root);
  const Rig& rig = world.true_rig();
  WriteFileAtomic(scan.Path(layout::kRig), rig_yaml);
  const int cameras = int(rig.cameras.size()), steps = rig.turntable.steps;
  const int lamps = int(rig.lamps.size()), directions = rig.NumLampDirections();
  int64_t total = 0;
  if (options.hdr) total += int64_t(cameras) * steps * directions;
  if (options.backgrounds) total += int64_t(cameras) * steps * (rig.backlight ? 2 : 1);
  Progress progress("truth scan", total);
  for (int s = 0; s < steps; ++s) {
    for (int c = 0; c < cameras; ++c) {
      const std::string cam = rig.cameras[c].id;
      if (options.hdr || options.masks) {
        for (int d = 0; d < (options.hdr ? directions : 1); ++d) {
          Image alpha;
          Image img = world.RenderView(c, s, d, false, &alpha);
          if (options.hdr) {
            img.metadata["srf.source"] = "simulator truth (linear radiance)";
            WriteExr(scan.Path(layout::HdrImage(cam, s, d / lamps, d % lamps)), img);
            progress.Advance();
          }
          if (options.masks && d == 0) {
            cv::Mat mask(alpha.height, alpha.width, CV_8UC1);
            for (int y = 0; y < alpha.height; ++y)
              for (int x = 0; x < alpha.width; ++x)
                mask.at<uint8_t>(y, x) = alpha.at(x, y, 0) >= 0.5f ? 255 : 0;
            WritePng(scan.Path(layout::TruthMask(cam, s)), mask);
          }
        }
      }
      spdlog::debug("truth scan: {} step {}: {} lamp directions{}{}", cam, s,
                    options.hdr ? directions : 0, options.masks ? ", mask" : "",
                    options.backgrounds ? ", background" : "");
      if (options.backgrounds) {
        WorldSnapshot w = world.ViewSnapshot(c, s, -1);
        w.content = hw::TableContent::kEmpty;
        w.lamps_on.assign(lamps, true);
        WriteExr(scan.Path(layout::BackgroundImage(cam, s)), world.Render(c, w));
        progress.Advance();
        if (rig.backlight) {
          w.lamps_on.assign(lamps, false);
          w.backlight_on = true;
          WriteExr(scan.Path(layout::Exr(layout::BacklitStem(cam, s))), world.Render(c, w));
          progress.Advance();
        }
      }
    }
  }
  progress.Finish();
  if (options.calibration)
    WriteFileAtomic(scan.Path(layout::kCalibratedRig), CalibratedRigToJson(TrueCalibration(world)));
  nlohmann::json opts = {{"hdr", options.hdr},
                         {"backgrounds", options.backgrounds},
                         {"calibration", options.calibration},
                         {"masks", options.masks}};
  StageRecord rec = scan.BeginStage("sim-truth", opts, {layout::kRig});
  std::vector<std::string> outputs;
  for (const char* dir : {layout::kHdr, layout::kBackgrounds, layout::kCalib, layout::kTruth})
    if (fs::exists(scan.Path(dir))) outputs.push_back(dir);
  scan.FinishStage(rec, outputs);
}

}  // namespace srf::sim
