#include "pipeline/score.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <fmt/format.h>
#include <opencv2/core.hpp>

#include "core/error.h"
#include "core/image_metrics.h"
#include "core/options.h"
#include "core/progress.h"
#include "core/rig.h"
#include "render/animation.h"
#include "render/render_stage.h"
#include "scan/layout.h"
#include "sim/target_captures.h"
#include "sim/truth_compare.h"
#include "sim/warped_truth.h"

namespace srf::pipeline {
namespace {

RigidWarp AsWarp(const Rigid3d& r) {
  RigidWarp w;
  w.rotation = r.rotation;
  w.translation_m = r.translation;
  return w;
}

bool IsIdentity(const Rigid3d& r) {
  return r.translation == Eigen::Vector3d::Zero() &&
         r.rotation.coeffs() == Eigen::Quaterniond::Identity().coeffs();
}

std::string FrameStem(int frame) { return fmt::format("frame_{:05d}", frame); }

}  // namespace

TruthFrameImage TraceTruthFrame(const sim::SimWorld& world, const render::FrameSpec& f,
                                const Rigid3d& est_from_true, double lamp_distance_m,
                                double scale) {
  const Rigid3d& T = est_from_true;
  const Rigid3d true_from_est = T.Inverse();
  Warp warp = f.warp;
  if (!IsIdentity(T)) {
    std::vector<WarpStep> steps{AsWarp(T)};
    for (const WarpStep& s : f.warp.steps()) steps.push_back(s);
    steps.push_back(AsWarp(true_from_est));
    warp = Warp(std::move(steps));
  }
  const sim::SurfaceMap map = sim::WarpSurfaceMap(warp);
  const sim::Tracer tracer(world.scene(), world.tracer().options(), &map);
  sim::ViewGeometry g;
  tracer.TraceView(f.camera.intrinsics, f.camera.cam_from_object * T, &g);
  const int w = f.camera.intrinsics.width, h = f.camera.intrinsics.height;
  TruthFrameImage out{Image(w, h, 3), Image(w, h, 1)};
  const Eigen::Vector3f lamp = world.scene().lamp_intensity;
  const float d2 = float(lamp_distance_m * lamp_distance_m);
  for (const render::LightSample& l : f.lights) {
    const Eigen::Vector3f rgb = l.rgb.cast<float>();
    if (l.point)
      tracer.ShadeLamp(g, true_from_est * l.position_or_direction, lamp.cwiseProduct(rgb),
                       out.radiance.data.data());
    else
      tracer.ShadeDirectional(g, true_from_est.rotation * l.position_or_direction,
                              lamp.cwiseProduct(rgb) / d2, out.radiance.data.data());
  }
  tracer.AddBackground(g, world.scene().backdrop_radiance, out.radiance.data.data());
  if (scale != 1)
    for (float& v : out.radiance.data) v *= float(scale);
  out.alpha.data = g.alpha;
  return out;
}

RadianceScale MeasureRadianceScale(sim::SimWorld& world, const fs::path& scan) {
  RadianceScale s;
  double num = 0, den = 0;
  const Rig& rig = world.nominal_rig();
  std::vector<Image> captures, truths;
  std::vector<std::vector<uint8_t>> masks;
  for (size_t c = 0; c < rig.cameras.size(); ++c) {
    const std::string& id = rig.cameras[c].id;
    const fs::path file = scan / layout::HdrImage(id, 0, 0, 0);
    if (!fs::exists(file))
      throw InputError(file.string(), "", "a captured image: the radiance scale is measured on it");
    const Image captured = ReadExr(file);
    Image alpha;
    const Image truth = world.RenderView(int(c), 0, 0, false, &alpha);
    if (captured.width != truth.width || captured.height != truth.height || captured.channels != 3)
      throw InputError(
          file.string(), "",
          fmt::format("an RGB image of {}x{} (the camera's size)", truth.width, truth.height));
    double n = 0, d = 0;
    for (size_t i = 0; i < alpha.data.size(); ++i) {
      if (alpha.data[i] < 1.f) continue;
      for (int k = 0; k < 3; ++k) {
        n += double(captured.data[3 * i + k]) * truth.data[3 * i + k];
        d += double(truth.data[3 * i + k]) * truth.data[3 * i + k];
      }
      ++s.pixels;
    }
    s.cameras.push_back(id);
    s.per_camera.push_back(d > 0 ? n / d : 0);
    num += n;
    den += d;
    masks.push_back(ObjectMask(alpha));
    captures.push_back(captured);
    truths.push_back(truth);
  }
  if (!(den > 0))
    throw InputError((scan / layout::kHdr).string(), "",
                     "captured images that show the object under lamp 0");
  s.k = num / den;
  for (size_t c = 0; c < captures.size(); ++c) {
    for (float& v : truths[c].data) v *= float(s.k);
    s.capture_psnr_db.push_back(ObjectPsnr(captures[c], truths[c], masks[c]));
  }
  return s;
}

ScanScore ScoreScan(const fs::path& scan, const ScoreOptions& o) {
  const Rig rig = sim::LoadSimulatedScanRig(scan, "score");
  const render::Animation anim = render::LoadAnimation(o.animation);
  const int end = o.end < 0 ? anim.frames : o.end;
  if (o.first < 0 || end > anim.frames || o.first >= end)
    throw InputError("<flags>", "--frames",
                     fmt::format("frames A:B with 0 <= A < B <= {} (the animation's), got {}:{}",
                                 anim.frames, o.first, o.end));
  const render::RenderScene scene = render::LoadRenderScene(scan, {});
  auto world = sim::SimWorld::FromRig(rig);
  ScanScore out;
  out.scene = world->scene().name;
  out.est_from_true = sim::CompareWithTruth(*world, scene.rig).est_from_true;
  out.scale = MeasureRadianceScale(*world, scan);
  const render::LightRig lights = anim.Lights(scene.rig);
  render::FrameRenderer renderer(scene, o.render);
  const fs::path dir = scan / layout::kScoreDir;
  if (o.write_images) {
    fs::create_directories(dir);
  } else {
    // No pictures of an earlier score stay beside a report/score.json they do not belong to.
    fs::remove_all(dir);
    fs::remove(scan / layout::kScoreSheet);
  }
  std::vector<fs::path> error_maps;
  Image prev_render, prev_truth;
  std::vector<uint8_t> prev_mask;
  double se_t = 0, peak_all = 0;
  int64_t n_t = 0;
  // The pictures' exposure: srf render's for this scan (its PNG frames look the same).
  const double exposure = render::AutoExposure(scan);
  Progress progress("score", end - o.first);
  for (int i = o.first; i < end; ++i) {
    const double t = anim.TimeOfFrame(i);
    const render::FrameSpec f =
        anim.Frame(t, i > o.first ? anim.TimeOfFrame(i - 1) : -1, scene.rig, lights);
    Image img;
    const auto t0 = std::chrono::steady_clock::now();
    renderer.Render(f, &img);
    FrameScore fs_;
    fs_.render_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const TruthFrameImage truth =
        TraceTruthFrame(*world, f, out.est_from_true, scene.lamp_distance_m, out.scale.k);
    const std::vector<uint8_t> mask = ObjectMask(truth.alpha);
    fs_.frame = i;
    fs_.time_s = t;
    fs_.psnr_db = ObjectPsnr(img, truth.radiance, mask);
    fs_.ssim = ObjectSsim(img, truth.radiance, mask);
    fs_.pixels = std::count(mask.begin(), mask.end(), uint8_t(1));
    peak_all = std::max(peak_all, MaskPeak(truth.radiance, mask));
    if (i > o.first)
      for (size_t p = 0; p < mask.size(); ++p) {
        if (!mask[p] || !prev_mask[p]) continue;
        for (int c = 0; c < 3; ++c) {
          const size_t k = 3 * p + c;
          const double d = (double(img.data[k]) - prev_render.data[k]) -
                           (double(truth.radiance.data[k]) - prev_truth.data[k]);
          se_t += d * d;
          ++n_t;
        }
      }
    if (o.write_images) {
      Image error(img.width, img.height, 3);
      for (size_t p = 0; p < mask.size(); ++p)
        for (int c = 0; c < 3; ++c)
          error.data[3 * p + c] =
              mask[p] ? std::abs(img.data[3 * p + c] - truth.radiance.data[3 * p + c]) : 0.f;
      Image error4 = error;
      for (float& v : error4.data) v *= 4;
      cv::Mat row;
      cv::hconcat(std::vector<cv::Mat>{TonemapToSrgb8(img, exposure),
                                       TonemapToSrgb8(truth.radiance, exposure),
                                       TonemapToSrgb8(error4, exposure)},
                  row);
      WritePng(dir / (FrameStem(i) + ".png"), row);
      const fs::path exr = dir / (FrameStem(i) + "_error.exr");
      WriteExr(exr, error, ExrPixelType::kFloat);
      WritePng(dir / (FrameStem(i) + "_error.png"), TonemapToSrgb8(error4, exposure));
      error_maps.push_back(exr);
    }
    out.frames.push_back(fs_);
    prev_render = std::move(img);
    prev_truth = truth.radiance;
    prev_mask = mask;
    progress.Advance();
  }
  progress.Finish();
  double sum_psnr = 0, sum_ssim = 0;
  out.psnr_min_db = out.frames.front().psnr_db;
  out.worst_frame = out.frames.front().frame;
  for (const FrameScore& s : out.frames) {
    sum_psnr += s.psnr_db;
    sum_ssim += s.ssim;
    if (s.psnr_db < out.psnr_min_db) out.psnr_min_db = s.psnr_db, out.worst_frame = s.frame;
  }
  out.psnr_mean_db = sum_psnr / double(out.frames.size());
  out.ssim_mean = sum_ssim / double(out.frames.size());
  if (n_t > 0 && peak_all > 0)
    out.temporal_psnr_db =
        se_t > 0 ? 10 * std::log10(peak_all * peak_all / (se_t / double(n_t))) : 200;
  if (o.write_images) render::WriteFrameSheet(error_maps, scan / layout::kScoreSheet);
  out.json = scan / layout::kScoreReport;
  WriteFileAtomic(out.json, ScanScoreToJson(out, o).dump(2) + "\n");
  return out;
}

nlohmann::json ScanScoreToJson(const ScanScore& s, const ScoreOptions& o) {
  nlohmann::json j;
  j["scene"] = s.scene;
  j["animation"] = fs::absolute(o.animation).lexically_normal().string();
  j["frames_range"] = {s.frames.empty() ? 0 : s.frames.front().frame,
                       s.frames.empty() ? 0 : s.frames.back().frame + 1};
  j["render_options"] = OptionsToJson(o.render);
  j["radiance_scale"] = {{"k", s.scale.k}, {"pixels", s.scale.pixels}};
  for (size_t c = 0; c < s.scale.cameras.size(); ++c) {
    j["radiance_scale"]["per_camera"][s.scale.cameras[c]] = s.scale.per_camera[c];
    j["radiance_scale"]["capture_psnr_db"][s.scale.cameras[c]] = s.scale.capture_psnr_db[c];
  }
  const Eigen::AngleAxisd aa(s.est_from_true.rotation);
  j["gauge"] = {{"rotation_deg", aa.angle() * 180 / 3.14159265358979323846},
                {"translation_m",
                 {s.est_from_true.translation.x(), s.est_from_true.translation.y(),
                  s.est_from_true.translation.z()}}};
  j["summary"] = {{"psnr_mean_db", s.psnr_mean_db}, {"psnr_min_db", s.psnr_min_db},
                  {"ssim_mean", s.ssim_mean},       {"temporal_psnr_db", s.temporal_psnr_db},
                  {"worst_frame", s.worst_frame},   {"frames", s.frames.size()}};
  nlohmann::json frames = nlohmann::json::array();
  for (const FrameScore& f : s.frames)
    frames.push_back({{"frame", f.frame},
                      {"time_s", f.time_s},
                      {"psnr_db", f.psnr_db},
                      {"ssim", f.ssim},
                      {"pixels", f.pixels},
                      {"render_s", f.render_s}});
  j["frames"] = frames;
  return j;
}

}  // namespace srf::pipeline
