// The tracer's whole-rig benchmark: renders every view under every lamp direction of
// a simulated rig, the way a capture uses the simulator (primary hits traced once per view, then
// one shade per lamp), and writes the timings to a JSON results file.
//
//   srf_sim_bench [--rig configs/rigs/sim-small.yaml] [--doll] [--views N] [--threads T]
//                 [--out sim-bench.json]
// --doll benchmarks configs/rigs/sim-doll.yaml; --views N renders only the first N views (evenly
// spread) and extrapolates the full-rig time, which the results file marks as such.

#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>

#include <fmt/format.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/fs.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "core/rig.h"
#include "sim/sim_world.h"

namespace {

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Benchmark the simulator's tracer over all views and lamps of a rig"};
  std::string rig_path = std::string(SRF_SOURCE_DIR) + "/configs/rigs/sim-small.yaml";
  std::string out = "sim-bench.json";
  bool doll = false;
  int views_wanted = 0, threads = 0;
  app.add_option("--rig", rig_path, "simulated rig file");
  app.add_flag("--doll", doll, "use configs/rigs/sim-doll.yaml (432 views x 60 lamps, 1360x1032)");
  app.add_option("--views", views_wanted, "render only this many views and extrapolate");
  app.add_option("--threads", threads, "worker threads (0: all cores)");
  app.add_option("--out", out, "results JSON");
  CLI11_PARSE(app, argc, argv);
  if (doll) rig_path = std::string(SRF_SOURCE_DIR) + "/configs/rigs/sim-doll.yaml";
  srf::SetThreadCount(threads);
  try {
    const srf::Rig rig = srf::LoadRig(rig_path);
    const auto t_setup = std::chrono::steady_clock::now();
    auto world = srf::sim::SimWorld::FromRig(rig);
    const double setup_s = Seconds(t_setup);
    const int cams = int(rig.cameras.size()), steps = rig.turntable.steps;
    const int all_views = cams * steps, lamps = rig.NumLampDirections();
    const int views = views_wanted > 0 ? std::min(views_wanted, all_views) : all_views;
    double trace_s = 0, shade_s = 0;
    double checksum = 0;
    // Every rendered image's bytes: two builds of the tracer render the same images exactly when
    // their digests agree (a change for speed must not change one bit).
    srf::Sha256 images_digest;
    const std::clock_t cpu0 = std::clock();
    srf::Progress progress("sim bench", views);
    for (int k = 0; k < views; ++k) {
      const int v = int(int64_t(k) * all_views / views);
      const int camera = v % cams, step = v / cams;
      const double table = world->true_rig().turntable.AngleDeg(step);
      auto t0 = std::chrono::steady_clock::now();
      srf::sim::ViewGeometry view;
      world->tracer().TraceView(world->true_rig().cameras[camera].intrinsics,
                                world->CamFromAcq(camera, table), &view);
      trace_s += Seconds(t0);
      t0 = std::chrono::steady_clock::now();
      std::vector<float> rgb(size_t(view.width) * view.height * 3);
      const int per_arm = int(rig.lamps.size());
      for (int j = 0; j < lamps; ++j) {
        std::fill(rgb.begin(), rgb.end(), 0.f);
        world->tracer().ShadeLamp(view,
                                  world->LampInAcq(j % per_arm, rig.ArmDeg(j / per_arm), table),
                                  world->scene().lamp_intensity, rgb.data());
        world->tracer().AddBackground(view, world->scene().backdrop_radiance, rgb.data());
        checksum += rgb[rgb.size() / 2];
        images_digest.Update(rgb.data(), rgb.size() * sizeof(float));
      }
      shade_s += Seconds(t0);
      progress.Advance();
    }
    progress.Finish();
    const double cpu_s = double(std::clock() - cpu0) / CLOCKS_PER_SEC;
    const double total = trace_s + shade_s;
    const double images = double(views) * lamps;
    const double scale = double(all_views) / views;
    nlohmann::json j;
    j["benchmark"] = "sim tracer: all views x lamps";
    j["rig"] = rig.name;
    j["scene"] = world->scene().name;
    j["image_size"] = {rig.cameras[0].intrinsics.width, rig.cameras[0].intrinsics.height};
    j["samples_per_pixel"] = world->config().samples_per_pixel;
    j["threads"] = srf::ThreadCount();
    j["views_rendered"] = views;
    j["views_in_rig"] = all_views;
    j["lamp_directions"] = lamps;
    j["images_rendered"] = images;
    j["setup_s"] = setup_s;
    j["trace_s"] = trace_s;
    j["shade_s"] = shade_s;
    j["total_s"] = total;
    // Process CPU time over the render: on a shared machine wall time includes waiting.
    j["cpu_s"] = cpu_s;
    j["images_per_second"] = images / total;
    j["full_rig_s"] = total * scale;
    j["full_rig_extrapolated"] = views < all_views;
    j["checksum"] = checksum;
    j["images_sha256"] = images_digest.FinalHex();
    srf::WriteFileAtomic(out, j.dump(2) + "\n");
    fmt::print(
        "{}: {} views x {} lamps, {}x{}, {} spp, {} threads: {:.2f} s ({:.1f} images/s), "
        "trace {:.2f} s, shade {:.2f} s, cpu {:.1f} s; full rig {:.1f} s{}\n",
        rig.name, views, lamps, rig.cameras[0].intrinsics.width, rig.cameras[0].intrinsics.height,
        world->config().samples_per_pixel, srf::ThreadCount(), total, images / total, trace_s,
        shade_s, cpu_s, total * scale, views < all_views ? " (extrapolated)" : "");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "srf_sim_bench: %s\n", e.what());
    return 1;
  }
  return 0;
}
