#pragma once
// The HTTP and WebSocket server of `srf view` (Boost.Beast): the page, the scene, stills, keys and
// the frame socket of docs/VIEWER.md, over one port.
//
// Threads: one I/O thread runs every connection asynchronously (Beast's tcp_stream with
// timeouts, so a client that stops reading or writing is dropped), and one render thread renders
// whatever the clients asked for, one frame at a time for all of them (the renderer uses every
// core for one frame). A socket client has at most one request waiting: a newer request replaces
// it (the last request wins), so no stale frames queue up.
//
//   MyFrameSource source(...);
//   ViewServer server(source, {.address = "127.0.0.1", .port = 0});
//   server.Start();            // binds, listens, starts both threads
//   server.url();              // http://127.0.0.1:PORT/?token=TOKEN
//   server.Wait();             // until Stop() (from a signal handler thread, a test)

#include <cstdint>
#include <memory>
#include <string>

#include "view/view_state.h"

namespace srf::view {

// One encoded frame.
struct EncodedFrame {
  std::string format;  // "jpeg" or "png"
  int width = 0, height = 0;
  double render_s = 0, encode_s = 0;
  int64_t visible_surfels = 0;
  int lights = 0;
  std::string bytes;  // the image file
};

enum class StillFormat { kPng, kExr };

// What the server shows. Called from the render thread only (Render, Still, Key) or from the I/O
// thread only (the others), never from two threads at once for one method group.
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual const ViewLimits& limits() const = 0;
  virtual const ViewState& initial_state() const = 0;
  // The /api/scene document (docs/VIEWER.md).
  virtual std::string SceneJson() const = 0;
  // A checked state (ParseViewState) rendered: draft frames as JPEG at DraftSize with the fast
  // preset, full frames as PNG. InputError for a state the scene cannot render (a warp amount
  // that makes its warp invalid); any other exception is a server error.
  virtual EncodedFrame Render(const ViewState& state, Quality quality) = 0;
  // The file bytes of a full-quality still.
  virtual std::string Still(const ViewState& state, StillFormat format) = 0;
  // The state as an animation file (YAML).
  virtual std::string Key(const ViewState& state) = 0;
};

struct ServerOptions {
  std::string address = "127.0.0.1";
  int port = 0;              // 0: any free port
  std::string token;         // "": MakeToken()
  int max_clients = 8;       // WebSocket clients at once
  int max_connections = 64;  // TCP connections at once (more are closed at accept)
  double timeout_s = 30;     // an HTTP request must arrive and be answered within this
};

class ViewServer {
 public:
  ViewServer(FrameSource& source, ServerOptions options);
  ~ViewServer();  // Stop()s and joins

  // Binds and starts the I/O and render threads. RuntimeError when the address cannot be bound.
  void Start();
  // Closes the listener and every connection; Wait() returns. Safe from any thread, twice.
  void Stop();
  // Until Stop().
  void Wait();

  int port() const;
  const std::string& token() const;
  std::string url() const;

  // Counters for tests and the log.
  struct Counters {
    int64_t http_requests = 0, refused = 0, frames = 0, dropped = 0, errors = 0;
    int clients = 0;  // WebSocket clients now
  };
  Counters counters() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace srf::view
