// srf sim render RIG --view C:T --lamp J --out F.exr: the simulator's truth for one view
// (camera C, table step T) under one lamp direction J (arm position x lamps + lamp), as linear
// radiance in a float EXR.

#include <chrono>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli/command.h"
#include "cli/usage.h"
#include "core/calibrated_rig.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/image.h"
#include "core/log.h"
#include "core/options.h"
#include "core/rig.h"
#include "core/warp.h"
#include "pipeline/score.h"
#include "render/animation.h"
#include "render/frame_renderer.h"
#include "scan/layout.h"
#include "sim/sim_world.h"
#include "sim/target_captures.h"
#include "sim/truth_compare.h"
#include "sim/truth_scan.h"
#include "sim/warped_truth.h"

namespace srf::cli {
namespace {

struct RenderArgs {
  std::shared_ptr<std::string> rig;
  std::string scene, view, lamp = "none", out, alpha, warp;
  bool backlight = false;
  int spp = 0;
  double time = 0;
};

// "C:T" with C a camera index or id.
void ParseView(const Rig& rig, const std::string& s, int* camera, int* step) {
  const size_t colon = s.find(':');
  if (colon == std::string::npos)
    throw InputError("<flags>", "--view", fmt::format("expected CAMERA:STEP, got \"{}\"", s));
  const std::string c = s.substr(0, colon), t = s.substr(colon + 1);
  *camera = -1;
  for (size_t i = 0; i < rig.cameras.size(); ++i)
    if (rig.cameras[i].id == c) *camera = int(i);
  try {
    size_t pos = 0;
    if (*camera < 0) {
      *camera = std::stoi(c, &pos);
      if (pos != c.size()) throw std::invalid_argument(c);
    }
    *step = std::stoi(t, &pos);
    if (pos != t.size()) throw std::invalid_argument(t);
  } catch (const std::exception&) {
    throw InputError(
        "<flags>", "--view",
        fmt::format("expected CAMERA:STEP (camera index or id, step index), got \"{}\"", s));
  }
}

int SimRender(const RenderArgs& a) {
  const Rig rig = LoadRig(*a.rig);
  if (!rig.sim.IsDefined())
    throw InputError(*a.rig, "sim", "not a simulated rig (rig.backend: sim with a sim section)");
  int camera = 0, step = 0;
  ParseView(rig, a.view, &camera, &step);
  int lamp = -1;
  if (a.lamp != "none") {
    try {
      size_t pos = 0;
      lamp = std::stoi(a.lamp, &pos);
      if (pos != a.lamp.size() || lamp < 0) throw std::invalid_argument(a.lamp);
    } catch (const std::exception&) {
      throw InputError("<flags>", "--lamp",
                       fmt::format("expected a lamp direction index or none, got \"{}\"", a.lamp));
    }
  }
  RequireParentFolder(a.out, "--out");
  if (!a.alpha.empty()) RequireParentFolder(a.alpha, "--alpha");
  const auto t0 = std::chrono::steady_clock::now();
  Rig effective = rig;
  if (a.spp > 0) effective.sim["samples_per_pixel"] = a.spp;
  auto world = sim::SimWorld::FromRig(effective, a.scene);
  Image alpha;
  Image img;
  if (a.warp.empty()) {
    img = world->RenderView(camera, step, lamp, a.backlight, &alpha);
  } else {
    if (a.backlight) throw InputError("<flags>", "--backlight", "not available with --warp");
    // An animation file's warps (a file of warps alone is one too).
    const render::Animation anim = render::LoadAnimation(a.warp);
    if (anim.warps.size() == 0)
      throw InputError(a.warp, "warps", "an animation file with warps (configs/anims/*.yaml)");
    const Warp warp = anim.warps.At(a.time);
    img = sim::RenderWarpedView(*world, warp, camera, step, lamp, &alpha);
    img.metadata["srf.warp"] = fmt::format("{} at t = {}", a.warp, a.time);
  }
  img.metadata["srf.source"] = "simulator truth (linear radiance)";
  img.metadata["srf.scene"] = world->scene().name;
  img.metadata["srf.view"] = fmt::format("{}:{}", camera, step);
  img.metadata["srf.lamp"] = a.lamp;
  WriteExr(a.out, img, ExrPixelType::kFloat);
  if (!a.alpha.empty()) WriteExr(a.alpha, alpha, ExrPixelType::kFloat);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  fmt::print("rendered {} view {} lamp {} ({}x{}, {} samples/pixel) to {} in {:.2f} s\n",
             world->scene().name, a.view, a.lamp, img.width, img.height,
             world->config().samples_per_pixel, a.out, s);
  return 0;
}

struct ScanArgs {
  std::shared_ptr<std::string> rig;
  std::string scene, out;
  bool no_hdr = false, no_backgrounds = false, no_calibration = false;
};

int SimScan(const ScanArgs& a) {
  const Rig rig = LoadRig(*a.rig);
  if (!rig.sim.IsDefined())
    throw InputError(*a.rig, "sim", "not a simulated rig (rig.backend: sim with a sim section)");
  auto world = sim::SimWorld::FromRig(rig, a.scene);
  sim::TruthScanOptions options;
  options.hdr = !a.no_hdr;
  options.backgrounds = !a.no_backgrounds;
  options.calibration = !a.no_calibration;
  const auto t0 = std::chrono::steady_clock::now();
  RequireParentFolder(a.out, "--out");
  sim::WriteTruthScan(*world, ReadFile(*a.rig), a.out, options);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  fmt::print("wrote the truth scan of {} ({} views, {} lamp directions) to {} in {:.1f} s\n",
             world->scene().name, rig.NumViews(), rig.NumLampDirections(), a.out, s);
  return 0;
}

struct CompareArgs {
  std::string scan;
  int stride = 4;
};

// The scan's calibration and hull against the truth of the simulated rig it was captured on.
int SimCompare(const CompareArgs& a) {
  const fs::path root(a.scan);
  const sim::ScanTruth t = sim::CompareScanWithTruth(root, a.stride);
  const sim::TruthComparison& e = t.calibration;
  fmt::print("calibration against the truth (largest over every view and lamp):\n");
  fmt::print(
      "  camera rotation {:.4f} deg, camera centre {:.3f} mm, focal {:.4f} %, lamp "
      "direction {:.3f} deg\n",
      e.rotation_deg, 1e3 * e.centre_m, 100 * e.focal_rel, e.lamp_deg);
  if (t.hull) {
    const sim::HullTruthComparison& h = *t.hull;
    fmt::print("hull against the true surface ({} true points, {} surfels):\n", h.points,
               h.surfels);
    fmt::print(
        "  outside the hull (over 1.5 px outside a silhouette): {} ({:.3f} %), 99th "
        "percentile {:.2f} mm, largest {:.2f} mm\n",
        h.outside, 100 * h.Fraction(), 1e3 * h.outside_p99_m, 1e3 * h.outside_max_m);
    fmt::print(
        "  surfels to the true surface: mean {:.3f} mm; {} surfels farther than {:.1f} mm "
        "(concavities)\n",
        1e3 * h.surfel_mean_m, h.surfels_far, 1e3 * h.reach_m);
  }
  WriteFileAtomic(root / layout::kTruthReport, sim::ScanTruthToJson(t).dump(2) + "\n");
  fmt::print("wrote {}\n", (root / layout::kTruthReport).string());
  return 0;
}

struct ScoreArgs {
  std::string scan, animation, frames, preset = "balanced", config;
  bool no_images = false;
  OptionFlags flags;
};

// Renders of the scan against the truth (pipeline/score.h).
int SimScore(const ScoreArgs& a) {
  pipeline::ScoreOptions o;
  o.animation = a.animation;
  render::RenderOptions::FromPreset(
      EnumFromName<render::RenderPreset>(a.preset, "<flags>", "--preset"), &o.render);
  if (!a.config.empty()) OptionsFromYaml(YamlMap::LoadFile(a.config), a.config, "", &o.render);
  ApplyOptionFlags(a.flags, &o.render);
  CheckOptions(o.render, "<flags>");
  if (!a.frames.empty() && !ParsePair(a.frames, ':', &o.first, &o.end))
    throw InputError("<flags>", "--frames", fmt::format("A:B, got \"{}\"", a.frames));
  o.write_images = !a.no_images;
  const pipeline::ScanScore s = pipeline::ScoreScan(a.scan, o);
  fmt::print("radiance scale {:.5g} (the scan's captured images over the truth; per camera",
             s.scale.k);
  for (size_t c = 0; c < s.scale.cameras.size(); ++c)
    fmt::print(" {} {:.4g}", s.scale.cameras[c], s.scale.per_camera[c]);
  fmt::print(")\ncaptured image against the truth (what the capture keeps), PSNR per camera:");
  for (size_t c = 0; c < s.scale.cameras.size(); ++c)
    fmt::print(" {} {:.2f} dB", s.scale.cameras[c], s.scale.capture_psnr_db[c]);
  fmt::print("\n{:>6} {:>8} {:>9} {:>7} {:>8} {:>9}\n", "frame", "time_s", "psnr_db", "ssim",
             "pixels", "render_s");
  for (const pipeline::FrameScore& f : s.frames)
    fmt::print("{:>6} {:>8.3f} {:>9.2f} {:>7.4f} {:>8} {:>9.3f}\n", f.frame, f.time_s, f.psnr_db,
               f.ssim, f.pixels, f.render_s);
  fmt::print(
      "{} frames of {} against the truth: PSNR mean {:.2f} dB, lowest {:.2f} dB (frame {}), "
      "SSIM mean {:.4f}, temporal PSNR {:.2f} dB\n",
      s.frames.size(), s.scene, s.psnr_mean_db, s.psnr_min_db, s.worst_frame, s.ssim_mean,
      s.temporal_psnr_db);
  fmt::print("wrote {}\n", s.json.string());
  return 0;
}

}  // namespace

std::vector<Registered> RegisterSim(CLI::App* parent) {
  CLI::App* sim = parent->add_subcommand("sim", "The simulated rig: render ground truth");
  sim->require_subcommand(1);
  CLI::App* render = sim->add_subcommand(
      "render", "Render the true linear radiance of one view under one lamp direction");
  auto a = std::make_shared<RenderArgs>();
  a->rig = AddRigArgument(render, /*required=*/true, "simulated rig file");
  render->add_option("--scene", a->scene, "scene name or file (default: the rig's sim.scene)");
  render->add_option("--view", a->view, "CAMERA:STEP (camera index or id, table step)")->required();
  render->add_option("--lamp", a->lamp,
                     "lamp direction arm_position*lamps+lamp, or none (backdrop only)");
  render->add_option("--out", a->out, "output EXR (float, linear RGB)")->required();
  render->add_option("--alpha", a->alpha, "also write the object mask (EXR, one channel)");
  render->add_flag("--backlight", a->backlight, "backlit plate behind the object");
  render->add_option("--warp", a->warp,
                     "deform the scene by the warps of this animation file "
                     "(configs/anims/*.yaml, core/warp.h); the truth of the deformed frame: "
                     "materials in the rotated frame of the paper's eqs. 7-10");
  render->add_option("--time", a->time,
                     "time at which the warp stack's keys are evaluated (default 0)");
  render->add_option("--spp", a->spp, "samples per pixel (default: the rig's)")
      ->check(IntegerBetween(1, 1024));
  CLI::App* scan = sim->add_subcommand(
      "scan",
      "Write a scan folder from the truth (hdr/, background/, calib/rig.json, truth/masks/) "
      "without devices or sensor, for the stages after acquisition");
  auto b = std::make_shared<ScanArgs>();
  b->rig = AddRigArgument(scan, /*required=*/true, "simulated rig file");
  scan->add_option("--scene", b->scene, "scene name or file (default: the rig's sim.scene)");
  scan->add_option("--out", b->out, "the scan folder to create (absent or empty)")->required();
  scan->add_flag("--no-hdr", b->no_hdr, "leave out the object's images");
  scan->add_flag("--no-backgrounds", b->no_backgrounds, "leave out the empty-table plates");
  scan->add_flag("--no-calibration", b->no_calibration, "leave out calib/rig.json");
  CLI::App* compare = sim->add_subcommand(
      "compare",
      "Compare a scan's calibration (calib/rig.json) and hull (hull/surfels.ply) with the truth "
      "of the simulated rig it was captured on; writes report/truth.json");
  auto c = std::make_shared<CompareArgs>();
  compare->add_option("scan", c->scan, "the scan folder")->required();
  compare->add_option("--stride", c->stride, "test every N-th true surface sample (default 4)")
      ->check(IntegerBetween(1, 1024));
  CLI::App* score = sim->add_subcommand(
      "score",
      "Render an animation of a scan taken on a simulated rig and compare every frame with the "
      "simulator's truth (same camera, lights, warp, time): PSNR and SSIM on the object, the "
      "temporal error, error maps; writes report/score.json");
  auto d = std::make_shared<ScoreArgs>();
  score->add_option("scan", d->scan, "the scan folder")->required();
  score->add_option("--anim", d->animation, "the animation (configs/anims/*.yaml)")->required();
  score->add_option("--frames", d->frames, "score frames A <= i < B only (A:B)");
  score->add_option(
      "--preset", d->preset,
      fmt::format("{} (default: balanced): as srf render's", NameList<render::RenderPreset>()));
  score->add_option("--config", d->config, "render options YAML (flags override it)");
  score->add_flag("--no-images", d->no_images,
                  "write report/score.json only (no error maps or contact sheet)");
  AddOptionFlags(score, render::RenderOptions{}, &d->flags);
  return {{sim, nullptr},
          {render, [a] { return SimRender(*a); }},
          {scan, [b] { return SimScan(*b); }},
          {compare, [c] { return SimCompare(*c); }},
          {score, [d] { return SimScore(*d); }}};
}

}  // namespace srf::cli
