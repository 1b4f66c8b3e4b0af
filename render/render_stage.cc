#include "render/render_stage.h"

#include <algorithm>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/fs.h"
#include "core/image.h"
#include "core/options.h"
#include "core/rig.h"
#include "scan/layout.h"
#include "scan/scan_folder.h"

namespace srf::render {

RenderStageResult RenderScan(const fs::path& scan, const RenderStageOptions& o, Force force) {
  CheckOptions(o.render);
  RequireFile(o.animation, "an animation file, configs/anims/*.yaml");
  const std::string stem = fs::path(o.animation).stem().string();
  RenderStageResult out;
  out.frames_dir = scan / layout::RenderFrames(stem);
  out.contact_sheet = scan / layout::RenderSheet(stem);
  if (o.video) out.video = scan / layout::RenderVideo(stem);

  nlohmann::json opts = OptionsToJson(o.render);
  opts["animation"] = fs::absolute(o.animation).string();
  opts["animation_sha256"] = Sha256File(o.animation);
  opts["video"] = o.video;
  opts["exposure"] = std::isnan(o.exposure) ? nlohmann::json("auto") : nlohmann::json(o.exposure);
  const std::vector<std::string> inputs = {layout::kCalibratedRig, layout::kSurfels,
                                           layout::kVisibility, layout::kReflectance};
  std::vector<std::string> outputs = {layout::RenderFrames(stem), layout::RenderSheet(stem)};
  if (o.video) outputs.push_back(layout::RenderVideo(stem));

  ScanLock lock(scan);
  ScanFolder folder = ScanFolder::Open(scan);
  StageRecord rec = folder.BeginStage("render", opts, inputs);
  if (force == Force::kIfStale && folder.IsUpToDate(rec)) {
    out.skipped = true;
    return out;
  }
  RenderJob job;
  job.scan = scan;
  job.animation = o.animation;
  job.out_dir = out.frames_dir;
  job.video = out.video.string();
  job.quiet = o.quiet;
  job.exposure = out.exposure = std::isnan(o.exposure) ? AutoExposure(scan) : o.exposure;
  out.job = RunRenderJob(job, o.render);
  WriteFrameSheet(out.job.images, out.contact_sheet);
  folder.FinishStage(rec, outputs);
  return out;
}

double AutoExposure(const fs::path& scan) {
  if (!fs::exists(scan / layout::kRig)) return 0;
  const Rig rig = LoadRig(scan / layout::kRig);
  // The object's image at step 0 under lamp direction 0 (docs/FORMATS.md, hdr/).
  const fs::path first = scan / layout::HdrImage(rig.cameras.at(0).id, 0, 0, 0);
  if (!fs::exists(first)) return 0;
  const Image im = ReadExr(first);
  std::vector<float> v(im.data.begin(), im.data.end());
  if (v.empty()) return 0;
  const auto k = size_t(0.995 * double(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k] > 0 && std::isfinite(v[k]) ? -std::log2(double(v[k])) - 0.5 : 0;
}

void WriteFrameSheet(const std::vector<fs::path>& exr_frames, const fs::path& out) {
  std::vector<fs::path> pngs;
  pngs.reserve(exr_frames.size());
  for (const auto& f : exr_frames) pngs.push_back(fs::path(f).replace_extension(".png"));
  std::sort(pngs.begin(), pngs.end());
  const size_t n = std::min<size_t>(12, pngs.size());
  if (n == 0) return;
  const int w = 256, cols = int(std::min<size_t>(4, n));
  std::vector<cv::Mat> tiles;
  int h = 0;
  for (size_t k = 0; k < n; ++k) {
    const size_t i = n == 1 ? 0 : k * (pngs.size() - 1) / (n - 1);
    cv::Mat im = cv::imread(pngs[i].string(), cv::IMREAD_COLOR);
    if (im.empty())
      throw RuntimeError(fmt::format("{}: not a readable PNG frame", pngs[i].string()));
    cv::resize(im, im, cv::Size(w, std::max(1, im.rows * w / im.cols)), 0, 0, cv::INTER_AREA);
    cv::putText(im, pngs[i].stem().string(), {6, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(255, 255, 255), 1);
    h = std::max(h, im.rows);
    tiles.push_back(im);
  }
  const int rows = int((n + cols - 1) / cols);
  cv::Mat sheet(rows * h, cols * w, CV_8UC3, cv::Scalar(40, 40, 40));
  for (size_t k = 0; k < tiles.size(); ++k)
    tiles[k].copyTo(sheet(cv::Rect(int(k % cols) * w, int(k / cols) * h, w, tiles[k].rows)));
  std::vector<uint8_t> png;
  cv::imencode(".png", sheet, png);
  WriteFileAtomic(out, std::string(png.begin(), png.end()));
}

}  // namespace srf::render
