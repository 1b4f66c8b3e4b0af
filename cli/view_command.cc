// srf view SCAN [--anim A] [--port N] [--listen ADDR]: the scan live in a web browser, rendered by
// the renderer on this machine (view/server.h, docs/VIEWER.md). Runs until Ctrl-C or SIGTERM.

#include <csignal>
#include <cstdio>

#include <fmt/format.h>

#include "cli/command.h"
#include "cli/usage.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "view/server.h"
#include "view/view_scene.h"

namespace srf::cli {
namespace {

struct ViewArgs {
  std::string scan, animation, listen = "127.0.0.1";
  int port = 8765;
};

bool IsLoopback(const std::string& address) {
  return address == "127.0.0.1" || address == "::1" || address.starts_with("127.");
}

int View(const ViewArgs& a) {
  view::ViewScene scene(a.scan, a.animation);
  // SIGINT and SIGTERM are taken by sigwait below, in this thread only: blocked before the
  // server's threads start, so they inherit the mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  view::ServerOptions options;
  options.address = a.listen;
  options.port = a.port;
  view::ViewServer server(scene, options);
  server.Start();
  if (!IsLoopback(a.listen))
    spdlog::warn(
        "srf view listens on {}: anyone who can reach it and has the URL can use the viewer",
        a.listen);
  // With -q the URL alone: it is what the command is for.
  if (IsQuiet())
    fmt::print("{}\n", server.url());
  else
    fmt::print("srf view: {} at {}x{}, {} warp layer(s); open\n  {}\n(Ctrl-C stops)\n",
               fs::path(a.scan).filename().string(), scene.initial_state().width,
               scene.initial_state().height, scene.limits().warp_layers, server.url());
  std::fflush(stdout);
  int signal = 0;
  sigwait(&signals, &signal);
  server.Stop();
  server.Wait();
  const view::ViewServer::Counters c = server.counters();
  if (!IsQuiet())
    fmt::print("srf view: stopped ({}): {} requests, {} frames, {} refused, {} dropped as stale\n",
               signal == SIGINT ? "SIGINT" : "SIGTERM", c.http_requests, c.frames, c.refused,
               c.dropped);
  return 0;
}

}  // namespace

std::vector<Registered> RegisterView(CLI::App* parent) {
  CLI::App* cmd = parent->add_subcommand(
      "view", "Serve the scan to a web browser, rendered live: orbit, move lights, bend it");
  auto a = std::make_shared<ViewArgs>();
  cmd->add_option("scan", a->scan,
                  "the scan folder (built: hull/surfels.ply, srf/reflectance.srfr)")
      ->required();
  cmd->add_option("--anim", a->animation,
                  "animation file (configs/anims/*.yaml): its camera, lights, timeline and warps "
                  "(default: captured view 0 under its first lamp, no warp)");
  cmd->add_option("--port", a->port, "TCP port (default 8765; 0: any free port)")
      ->check(CLI::Range(0, 65535));
  cmd->add_option("--listen", a->listen,
                  "address to listen on (default 127.0.0.1; another address is reachable from "
                  "elsewhere and warns)");
  return {{cmd, [a] { return View(*a); }}};
}

}  // namespace srf::cli
